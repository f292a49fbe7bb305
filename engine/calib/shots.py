"""Showing frames and capturing them through the device ports (the procedure's one way to
take pictures), and the frames it shows most."""

from __future__ import annotations

import numpy as np

from engine.base.frames import FrameFormat


def shoot(projector, camera, frames, ids) -> np.ndarray:
    """Show each frame and capture it: (n, *frame_shape) -> (n, count, rows, cols) captures."""
    out = []
    for frame in frames:
        projector.show(np.ascontiguousarray(frame), frame_id=next(ids))
        image = np.asarray(camera.capture().image)
        out.append(image if image.ndim == 3 else image[None])
    return np.stack(out)


def in_frame(patterns: np.ndarray, region_rc, fmt: FrameFormat, index: int = 0) -> np.ndarray:
    """Region-sized patterns (n, h, w) placed in full projector frames (n, *array_shape)."""
    r0, c0, h, w = region_rc
    frames = np.zeros((len(patterns), *fmt.array_shape), fmt.dtype)
    frames[:, index, r0:r0 + h, c0:c0 + w] = patterns
    return frames


def flat_frame(fmt: FrameFormat, level) -> np.ndarray:
    """One frame (1, *array_shape) of ``fmt`` with every pixel at ``level``."""
    return np.full((1, *fmt.array_shape), level, fmt.dtype)

"""Multiscale levels: each level halves rows and columns by a NaN-aware 2 x 2 mean."""

from __future__ import annotations

import warnings

import numpy as np

# The coarsest level keeps at least this many pixels on its shorter side (a thumbnail napari
# shows while zoomed out; smaller levels save nothing worth a file).
MIN_SIDE_PX = 64


def level_count(shape_rc, *, min_side_px: int = MIN_SIDE_PX) -> int:
    """How many levels (the full size included) a (rows, cols) image gets."""
    side, count = min(int(v) for v in shape_rc), 1
    while side // 2 >= min_side_px:
        side //= 2
        count += 1
    return count


def halved(image: np.ndarray) -> np.ndarray:
    """(..., rows // 2, cols // 2) float32: the mean of each 2 x 2 block over its finite
    values, NaN where all four are NaN (an odd last row or column is dropped)."""
    image = np.asarray(image, np.float32)
    rows, cols = image.shape[-2] // 2 * 2, image.shape[-1] // 2 * 2
    blocks = image[..., :rows, :cols].reshape(*image.shape[:-2], rows // 2, 2, cols // 2, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN blocks give NaN, as wanted
        return np.nanmean(blocks, axis=(-3, -1)).astype(np.float32)


def pyramid(image: np.ndarray, *, levels: int | None = None) -> list[np.ndarray]:
    """[image, halved(image), ...]: ``levels`` arrays (default ``level_count``), full size first."""
    image = np.asarray(image, np.float32)
    levels = level_count(image.shape[-2:]) if levels is None else int(levels)
    out = [image]
    for _ in range(levels - 1):
        out.append(halved(out[-1]))
    return out

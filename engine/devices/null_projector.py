"""A projector that shows nothing: it checks each frame and keeps the last one.

For bring-your-own-frames work (``sac plan`` writes the frames, another tool shows them) and
for tests of anything that drives a ``Projector``.
"""

from __future__ import annotations

import time

import numpy as np

from engine.base.frames import check_frame
from engine.base.ports import OpenedInWith, Presented
from engine.errors import SacError


class NullProjector(OpenedInWith):
    """A ``Projector`` that records frames instead of showing them.

    Parameters
    ----------
    frame_shape : (count, rows, cols) or (count, rows, cols, channels) of the frames to take.
    frame_dtype : "uint8" or "uint16".

    Attributes
    ----------
    last_frame : copy of the last frame shown, or None.
    last_frame_id : its id, or None.
    shown : number of frames shown since ``open``.
    """

    def __init__(self, frame_shape: tuple[int, ...], frame_dtype="uint8"):
        shape = tuple(int(n) for n in frame_shape)
        if len(shape) not in (3, 4) or min(shape) < 1:
            raise SacError(f"frame_shape={tuple(frame_shape)} must be (count, rows, cols) "
                           "or (count, rows, cols, channels) of positive sizes")
        dtype = np.dtype(frame_dtype)
        if dtype not in (np.uint8, np.uint16):
            raise SacError(f"frame_dtype={frame_dtype} must be uint8 or uint16")
        self.frame_shape = shape
        self.frame_dtype = dtype
        self.last_frame: np.ndarray | None = None
        self.last_frame_id: int | None = None
        self.shown = 0
        self._open = False

    def open(self) -> None:
        self._open = True
        self.shown = 0

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        """Check ``frame`` (``SacError`` on wrong shape/dtype), keep a copy, return at once."""
        if not self._open:
            raise SacError("null projector: show() called before open()")
        check_frame(frame, shape=self.frame_shape, dtype=self.frame_dtype,
                    what=f"projector frame {frame_id}")
        # A copy: the caller may reuse its buffer for the next frame.
        self.last_frame = np.array(frame, copy=True)
        self.last_frame_id = int(frame_id)
        self.shown += 1
        return Presented(frame_id=int(frame_id), timestamp_s=time.monotonic())

    def close(self) -> None:
        self._open = False

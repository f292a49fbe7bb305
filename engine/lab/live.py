"""Live display helpers: the newest-frame slot, a redraw throttle, view mosaics, downsampling."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from engine.errors import SacError


class LatestSlot:
    """A one-slot queue: ``put`` replaces what is there, ``take`` returns the newest item once.

    The producer (an acquisition thread) never waits and memory stays one item however slow
    the display is. ``dropped`` counts items replaced before anyone took them.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._item = None
        self._fresh = False
        self.put_count = 0
        self.dropped = 0

    def put(self, item) -> None:
        with self._lock:
            if self._fresh:
                self.dropped += 1
            self._item, self._fresh = item, True
            self.put_count += 1

    def take(self):
        """The newest item if it was not taken yet, else None."""
        with self._lock:
            if not self._fresh:
                return None
            self._fresh = False
            return self._item

    @property
    def fresh(self) -> bool:
        """Whether an item is waiting to be taken."""
        with self._lock:
            return self._fresh

    def peek(self):
        """The newest item, taken or not (None before the first ``put``)."""
        with self._lock:
            return self._item


class Throttle:
    """``ready()`` is True at most once per ``interval_s`` (e.g. 1/30 s for a 30 Hz redraw)."""

    def __init__(self, interval_s: float, *, clock=time.monotonic):
        if not interval_s >= 0:
            raise SacError(f"interval_s must be >= 0, got {interval_s}")
        self.interval_s = float(interval_s)
        self._clock = clock
        self._last = -np.inf

    def ready(self) -> bool:
        now = self._clock()
        if now - self._last >= self.interval_s:
            self._last = now
            return True
        return False


def mosaic(views: np.ndarray, *, grid_cols: int | None = None, gap_px: int = 2,
           fill: float = np.nan) -> np.ndarray:
    """Views (V, rows, cols) tiled row-major into one float32 image with ``gap_px`` between.

    ``grid_cols`` defaults to ceil(sqrt(V)); gaps and empty cells hold ``fill``.
    """
    views = np.asarray(views)
    if views.ndim != 3 or views.shape[0] == 0:
        raise SacError(f"views must be (V, rows, cols) with V >= 1, got shape {views.shape}")
    count, rows, cols = views.shape
    grid_cols = int(np.ceil(np.sqrt(count))) if grid_cols is None else int(grid_cols)
    if grid_cols < 1:
        raise SacError(f"grid_cols must be >= 1, got {grid_cols}")
    grid_rows = -(-count // grid_cols)
    out = np.full((grid_rows * (rows + gap_px) - gap_px, grid_cols * (cols + gap_px) - gap_px),
                  fill, np.float32)
    for k in range(count):
        r, c = divmod(k, grid_cols)
        out[r * (rows + gap_px):r * (rows + gap_px) + rows,
            c * (cols + gap_px):c * (cols + gap_px) + cols] = views[k]
    return out


def _grey(frame: np.ndarray) -> np.ndarray:
    """The first device of a stack, green channel of a colour frame: (rows, cols)."""
    image = np.asarray(frame)
    if image.ndim == 4 or (image.ndim == 3 and image.shape[-1] not in (3, 4)):
        image = image[0]
    if image.ndim == 3:
        image = image[..., 1]  # green: the sensor's luminance-like channel
    if image.ndim != 2:
        raise SacError(f"camera frame must be 2-D or a stack of them, got shape {np.shape(frame)}")
    return image


def _stride(shape, max_side_px: int) -> int:
    """The smallest integer s making both sides of ``shape`` / s at most ``max_side_px``."""
    return max(1, -(-max(shape) // int(max_side_px)))


def display_frame(frame: np.ndarray, *, max_side_px: int = 2048) -> np.ndarray:
    """A camera frame reduced for the screen: first device of a stack, grey, strided.

    frame : (rows, cols), (count, rows, cols) or (count, rows, cols, 3), any dtype.
    Returns a view (rows', cols') of the same dtype, every s-th pixel with s the smallest
    integer making both sides <= ``max_side_px`` (no copy, no resampling: the display
    thread's cost stays proportional to the pixels actually drawn).
    """
    image = _grey(frame)
    step = _stride(image.shape, max_side_px)
    return image[::step, ::step]


@dataclass(frozen=True)
class Strided:
    """An image shown at every ``step``-th pixel of a larger one: ``image[r, c]`` is pixel
    ``(r * step, c * step)`` of the original (the view draws it at the original size and
    reads out original coordinates)."""

    image: np.ndarray
    step: int


def strided_camera_view(frame: np.ndarray, *, max_side_px: int = 1024) -> Strided:
    """A camera frame as the live view draws it: ``display_frame`` with its stride.

    1024 px a side is about twice the camera pane on a 1600x1000 screen, so a 2x zoom stays
    sharp while the GUI thread draws a fraction of a 6-megapixel frame.
    """
    image = _grey(frame)
    step = _stride(image.shape, max_side_px)
    return Strided(image[::step, ::step], step)


class GapMeter:
    """Longest gap between successive ``tick`` calls: a timer that should fire every few ms on
    the GUI thread ticks it, so the longest gap is the longest time that thread was blocked."""

    def __init__(self, *, clock=time.monotonic):
        self._clock = clock
        self._last: float | None = None
        self.longest_s = 0.0
        self.ticks = 0

    def tick(self) -> float:
        now = self._clock()
        if self._last is not None:
            self.longest_s = max(self.longest_s, now - self._last)
        self._last = now
        self.ticks += 1
        return self.longest_s

    def reset(self) -> None:
        self._last, self.longest_s, self.ticks = None, 0.0, 0

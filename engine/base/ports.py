"""The two ports acquisition knows: a ``Projector`` and a ``Camera``, and what they exchange.

Adapters (``engine.devices``: simulated bench, OpenCV capture, RAW folder, null projector,
fullscreen window) implement these protocols; the sequencer and the GUI see nothing else. They
sit in the bottom layer so that the simulator, the sessions and the devices share them without
importing each other. A port raises ``engine.errors.DeviceError`` (named here too, as the
ports' own vocabulary: ``from engine.base.ports import DeviceError`` keeps working).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from engine.errors import DeviceError  # noqa: F401  (the ports' error, named with them)


class CaptureTimeout(DeviceError):
    """The camera delivered no frame in time."""


@dataclass(frozen=True)
class Presented:
    """What a projector reports once a frame is on the screen."""

    frame_id: int
    timestamp_s: float  # time.monotonic() when the frame was presented


@dataclass(frozen=True)
class CapturedFrame:
    """One camera frame with its metadata.

    Attributes
    ----------
    image : (rows, cols) or (rows, cols, channels), uint16/uint8/float32; what the sensor gave.
    timestamp_s : time.monotonic() at capture.
    exposure_s, gain : the settings in force.
    source_path : the file the frame came from, for cameras that read files (RAW as delivered).
    meta : anything else the adapter knows (JSON-ready).
    """

    image: np.ndarray
    timestamp_s: float
    exposure_s: float
    gain: float = 1.0
    source_path: str | None = None
    meta: dict = field(default_factory=dict)


class OpenedInWith:
    """``with device:`` opens a port and closes it again; the adapters inherit it."""

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@runtime_checkable
class Projector(Protocol):
    """A physical projector (or an array of them) that shows whole frames.

    ``frame_shape`` is the shape of the array ``show`` takes: ``(count, rows, cols)`` for
    ``count`` physical projectors, in ``frame_dtype``.
    """

    frame_shape: tuple[int, ...]
    frame_dtype: np.dtype

    def open(self) -> None: ...

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        """Show ``frame``; return once it is presented (raises ``DeviceError``)."""
        ...

    def close(self) -> None: ...


@runtime_checkable
class Camera(Protocol):
    """A physical camera (or an array of them, stacked on the first axis)."""

    frame_shape: tuple[int, ...]
    exposure_s: float
    gain: float

    def open(self) -> None: ...

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        """Capture one frame (raises ``CaptureTimeout`` / ``DeviceError``)."""
        ...

    def close(self) -> None: ...

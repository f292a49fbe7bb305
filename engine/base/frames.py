"""Frame formats and the frame check every producer and consumer of frames shares.

Bottom layer: the calibration, the rig designs, the simulator, the devices and the sessions
all describe and check frames with these, so none of them imports another for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import SacError


@dataclass(frozen=True)
class FrameFormat:
    """Shape and dtype of the frames one kind of physical device takes or gives.

    ``count`` physical devices, each of ``shape_rc`` (rows, cols) and ``dtype``
    (``"uint8"`` or ``"uint16"``); ``channels`` is 1 for grey or 3 for colour.
    """

    count: int
    shape_rc: tuple[int, int]
    dtype: str
    channels: int = 1
    white_level: int | None = None  # the largest code the sensor delivers (12-bit in uint16: 4095)

    @property
    def array_shape(self) -> tuple[int, ...]:
        """Shape of the array holding one frame for every physical device."""
        shape = (self.count, *self.shape_rc)
        return shape + ((self.channels,) if self.channels > 1 else ())

    @property
    def max_value(self) -> int:
        return int(np.iinfo(self.dtype).max)

    @property
    def saturation_level(self) -> int:
        """Codes at or above this are saturated."""
        return int(self.white_level) if self.white_level is not None else self.max_value


def check_frame(frame: np.ndarray, *, shape: tuple[int, ...], dtype, what: str = "frame") -> None:
    """Raise ``SacError`` naming the mismatch when ``frame`` is not of ``shape`` and ``dtype``."""
    if not isinstance(frame, np.ndarray):
        raise SacError(f"{what} must be a numpy array, got {type(frame).__name__}")
    if tuple(frame.shape) != tuple(shape):
        raise SacError(f"{what} has shape {tuple(frame.shape)}, expected {tuple(shape)}")
    if frame.dtype != np.dtype(dtype):
        raise SacError(f"{what} has dtype {frame.dtype}, expected {np.dtype(dtype)}")


#: The dtypes a camera frame may have (and a session stores): the cameras' integer codes, or
#: linear float32 from adapters that deliver linear images.
STORED_DTYPES = ("uint8", "uint16", "float32")


def as_stack(image: np.ndarray, fmt: FrameFormat, *, what: str) -> np.ndarray:
    """``image`` as (count, rows, cols[, channels]), checked against the camera format.

    The one conversion of a camera port's frame: done once where a frame enters (the
    sequencer, live mode's port capture, the lab's matte relight, a session's frames read
    back), and everything downstream takes the stack. A single camera may deliver
    (rows, cols[, channels]); that gains the leading axis.
    """
    image = np.asarray(image)
    expected = fmt.array_shape
    if fmt.count == 1 and image.shape == expected[1:]:
        image = image[None]
    if image.shape != expected:
        raise SacError(f"{what} has shape {tuple(image.shape)}, expected {expected} "
                       f"(camera format {fmt.count} x {fmt.shape_rc[0]}x{fmt.shape_rc[1]})")
    if image.dtype.name not in STORED_DTYPES:
        raise SacError(f"{what} has dtype {image.dtype}, expected one of {', '.join(STORED_DTYPES)}")
    return image

"""24 binary patterns per 24-bit RGB frame, in the order a DLP controller plays its bit-planes.

In pattern-sequence ("video pattern") mode a DLP controller takes an ordinary 24-bit RGB video
frame and shows its 24 bit-planes one after another as binary patterns, each for a fraction of
the frame time, pulsing a trigger output per pattern: at 60 Hz, 1440 binary patterns per second,
a camera triggered per bit-plane following them.

Bit-plane order (``ORDERS``):

- ``"dlpc350"`` (TI DLPC350, DLP LightCrafter 4500): bit-planes G0..G7, R0..R7, B0..B7, each
  colour least significant bit first. Source: *DLPC350 Programmer's Guide* (TI DLPU010),
  table "Pattern Number Mapping" (pattern numbers 0-23 = G0-G7, R0-R7, B0-B7), and *DLP
  LightCrafter 4500 User's Guide* (DLPU011), figure 4-1 "Relationship Between Bit-Planes and
  24-bit RGB Images".
- ``"dlpc900"`` (TI DLPC900: DLP6500, DLP9000): the same G, R, B designation of a 24-bit
  image's bit-planes in its pattern display LUT (*DLPC900 Programmer's Guide*, TI DLPU018,
  "Pattern Display LUT Definition": bit position 0-23 within the 24-bit image). Check the LUT
  of the firmware in use: the order is what the LUT says, this is its default mapping.
- ``"rgb"``: R0..R7, G0..G7, B0..B7 (controllers that play red first, e.g. the DLPC200 example
  of the DLP5500 data sheet, TI DLPS013, plays "the eight red bits" first).

Frames are (rows, cols, 3) uint8 in R, G, B channel order (as a video port carries them;
convert to BGR only to write them with OpenCV).
"""

from __future__ import annotations

import numpy as np

from engine.base.plan import DLP_ORDERS
from engine.errors import SacError

PLANES_PER_FRAME = 24
_CHANNEL = {"R": 0, "G": 1, "B": 2}


def _order(colours: str) -> tuple[tuple[int, int], ...]:
    return tuple((_CHANNEL[c], bit) for c in colours for bit in range(8))


#: pattern k of a frame -> (channel index in RGB, bit); see the module docstring for sources.
ORDERS = {"dlpc350": _order("GRB"), "dlpc900": _order("GRB"), "rgb": _order("RGB")}
assert tuple(ORDERS) == DLP_ORDERS


def check_order(order: str) -> tuple[tuple[int, int], ...]:
    if order not in ORDERS:
        raise SacError(f"unknown DLP bit-plane order {order!r} (expected one of {', '.join(ORDERS)})")
    return ORDERS[order]


def bitplane_name(k: int, order: str = "dlpc350") -> str:
    """The controller's name of pattern ``k`` of a frame, e.g. ``"G3"``."""
    channel, bit = check_order(order)[int(k) % PLANES_PER_FRAME]
    return f"{'RGB'[channel]}{bit}"


def pack_bitplanes(patterns: np.ndarray, *, order: str = "dlpc350") -> np.ndarray:
    """Pack up to 24 binary patterns into one 24-bit RGB frame.

    Parameters
    ----------
    patterns : (n, rows, cols) bool (or 0/1, or 0/255 uint8), n <= 24; pattern k goes to the
        k-th bit-plane the controller plays. Missing planes (n < 24) stay dark.
    order : a key of ``ORDERS``.

    Returns
    -------
    (rows, cols, 3) uint8, R, G, B.
    """
    planes = check_order(order)
    patterns = np.asarray(patterns)
    if patterns.ndim != 3 or not 1 <= patterns.shape[0] <= PLANES_PER_FRAME:
        raise SacError(f"DLP frame: expected (n <= 24, rows, cols) patterns, got shape {patterns.shape}")
    values = np.unique(patterns)
    if patterns.dtype != bool and not (set(values.tolist()) <= {0, 1} or set(values.tolist()) <= {0, 255}):
        raise SacError("DLP frame: bit-plane patterns must be binary (0/1 or 0/255); grey levels "
                       "cannot be shown as one bit-plane")
    on = patterns.astype(bool)
    frame = np.zeros((*patterns.shape[1:], 3), np.uint8)
    for k in range(on.shape[0]):
        channel, bit = planes[k]
        frame[..., channel] |= on[k].astype(np.uint8) << bit
    return frame


def unpack_bitplanes(frame: np.ndarray, *, order: str = "dlpc350") -> np.ndarray:
    """The 24 binary patterns of a 24-bit RGB frame, in play order: (24, rows, cols) bool."""
    planes = check_order(order)
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise SacError(f"DLP frame must be (rows, cols, 3) uint8, got {frame.shape} {frame.dtype}")
    return np.stack([(frame[..., c] >> bit) & 1 for c, bit in planes]).astype(bool)


def bitplane_of_step(index: int) -> tuple[int, int]:
    """(packed frame, bit-plane) of plan step ``index``: steps fill frames 24 at a time."""
    return divmod(int(index), PLANES_PER_FRAME)


def step_bitplane(plan, step) -> dict | None:
    """Where a plan's DLP plays ``step``: ``{"frame", "plane", "name"}`` (None without a DLP)."""
    if plan.dlp is None:
        return None
    frame, plane = bitplane_of_step(step.index)
    return {"frame": frame, "plane": plane, "name": bitplane_name(plane, plan.dlp["order"])}

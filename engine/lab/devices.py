"""Device plumbing of the lab: a projector whose frames also go to a window, screen checks."""

from __future__ import annotations

import numpy as np

from engine.base.ports import Presented
from engine.errors import SacError
from engine.lab.live import LatestSlot


class MirroredProjector:
    """A ``Projector`` that shows each frame on ``primary`` and on an optional ``mirror``.

    On the simulated bench the simulated projector (``primary``) is what lights the scene;
    the fullscreen window on the projector screen (``mirror``) shows the same frame, and its
    presentation time is the one reported to the sequencer. The mirror is opened and closed by
    its owner (the GUI, which opens it before a run so a refusal costs no session), so
    ``open``/``close`` only reach ``primary``. ``shown`` (a ``LatestSlot``, shareable between
    runs) holds the newest ``(frame_id, frame)`` for the preview dock.
    """

    def __init__(self, primary, mirror=None, *, shown: LatestSlot | None = None):
        self.primary = primary
        self.mirror = mirror
        self.frame_shape = tuple(primary.frame_shape)
        self.frame_dtype = np.dtype(primary.frame_dtype)
        if mirror is not None and (tuple(mirror.frame_shape) != self.frame_shape
                                   or np.dtype(mirror.frame_dtype) != self.frame_dtype):
            raise SacError(f"projector window takes {tuple(mirror.frame_shape)} "
                           f"{np.dtype(mirror.frame_dtype)} frames, the rig's projector "
                           f"{self.frame_shape} {self.frame_dtype}")
        self.shown = LatestSlot() if shown is None else shown

    def open(self) -> None:
        self.primary.open()

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        presented = self.primary.show(frame, frame_id=frame_id)
        if self.mirror is not None:
            presented = self.mirror.show(frame, frame_id=frame_id)
        self.shown.put((int(frame_id), frame))
        return presented

    def close(self) -> None:
        self.primary.close()


def screen_check(screens, screen_name: str, frame_shape) -> str | None:
    """Why the projector window cannot go on ``screen_name``, or None when it can.

    screens : ``[(name, (width_px, height_px), device_pixel_ratio), ...]`` as
        ``engine.devices.fullscreen.available_screens`` lists them (physical pixels).
    frame_shape : the projector's frame shape (1, rows, cols[, 3]).
    """
    names = [s[0] for s in screens]
    if len(screens) < 2:
        return (f"the projector window needs a second screen; there is only "
                f"{', '.join(names) or 'none'} (the windowed preview shows the frames)")
    match = [s for s in screens if s[0] == screen_name]
    if not match:
        return f"screen {screen_name!r} is not connected; available: {', '.join(names)}"
    _, (width, height), _ = match[0]
    rows, cols = int(frame_shape[1]), int(frame_shape[2])
    if (width, height) != (cols, rows):
        return (f"screen {screen_name} is {width}x{height} px but the projector's native size "
                f"is {cols}x{rows}; set the projector to its native mode")
    return None

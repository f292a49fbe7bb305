"""Device plumbing of the lab: the one owner of the open devices and the leases jobs take
from it, a projector whose frames also go to a window, screen checks."""

from __future__ import annotations

import threading

import numpy as np

from engine.base.ports import Presented
from engine.errors import SacError
from engine.lab.live import LatestSlot


class DeviceLease:
    """The bench's ports held by one job (an acquisition, live mode, live confocal, a snap,
    lighting through a matte) until :meth:`release` (or the end of a ``with`` block).

    projector : the port to show frames on (mirrored to the projector window, if one is open).
    camera : the camera port.
    what : the job holding them, named in the refusal of the next one.
    """

    def __init__(self, owner: "DeviceOwner", what: str, projector, camera, until=None):
        self.owner, self.what, self.projector, self.camera = owner, what, projector, camera
        self._until = until  # a job with a ``finished`` flag: the lease ends with it
        self.released = False

    @property
    def active(self) -> bool:
        return not (self.released or (self._until is not None and self._until.finished))

    def hold_until(self, job) -> None:
        """Keep the lease until ``job.finished`` (an acquisition running on its own threads)."""
        self._until = job

    def release(self) -> None:
        self.owner._release(self)

    def __enter__(self) -> "DeviceLease":
        return self

    def __exit__(self, *exc) -> None:
        if self._until is None:
            self.release()


class DeviceOwner:
    """The one owner of the bench's devices: every job takes a :class:`DeviceLease` from it,
    and a second job is refused (never queued) while one holds them, so two threads never
    drive the camera and projector at once."""

    def __init__(self):
        self._lock = threading.Lock()
        self._lease: DeviceLease | None = None

    def take(self, what: str, projector, camera, *, job: str = "another action") -> DeviceLease:
        """A lease on these ports for ``what``, held by ``job`` (named when the next one is
        refused); ``SacError`` naming the holder while one holds them."""
        with self._lock:
            if self._lease is not None and self._lease.active:
                raise SacError(f"cannot {what}: the camera and projector are busy with another "
                               f"action ({self._lease.what})")
            self._lease = DeviceLease(self, job, projector, camera)
            return self._lease

    def _release(self, lease: DeviceLease) -> None:
        with self._lock:
            lease.released = True
            if self._lease is lease:
                self._lease = None

    @property
    def holder(self) -> str | None:
        """The job holding the devices, or None."""
        lease = self._lease
        return lease.what if lease is not None and lease.active else None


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

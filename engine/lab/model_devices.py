"""The lab model's devices (a part of ``LabModel``): the one owner of the open ports, the
leases jobs take from it, the projector port mirrored to the projector window, a snap.

Every job that drives the camera or the projector (an acquisition until it finishes, live
mode and live confocal until stopped, a snap, lighting through a matte) takes its ports from
:meth:`DeviceJobs.lease`, so none goes past the device lock or the projector-window mirror.
Uses the model's ``_need_bench``, ``_idle``, ``mirror`` and ``shown``.
"""

from __future__ import annotations

import numpy as np

from engine.base.ports import DeviceError
from engine.errors import SacError
from engine.lab.devices import DeviceLease, DeviceOwner, MirroredProjector


class DeviceJobs:
    devices: DeviceOwner

    def lease(self, what: str, *, job: str = "another action", camera=None) -> DeviceLease:
        """The bench's ports for ``what`` (refused while an acquisition runs or another job
        holds them); ``job`` names the holder in the next refusal. ``camera`` replaces the
        bench's camera (tests: a camera that stops)."""
        self._idle(what)
        lease = self.devices.take(what, self.projector(), camera or self._need_bench().camera,
                                  job=job)
        try:
            self._idle(what)  # an acquisition may have started meanwhile
        except SacError:
            lease.release()
            raise
        return lease

    def projector(self) -> MirroredProjector:
        """The projector port jobs use: the rig's projector, mirrored to the projector window."""
        return MirroredProjector(self._need_bench().projector, self.mirror, shown=self.shown)

    def projector_format(self) -> tuple[tuple[int, ...], np.dtype]:
        """The projector port's frame shape and dtype (what a projector window must take)."""
        projector = self._need_bench().projector
        return tuple(projector.frame_shape), np.dtype(projector.frame_dtype)

    def set_mirror(self, projector) -> None:
        """Mirror every projector frame to ``projector`` (the projector window), or stop
        mirroring with None; refused while an acquisition runs."""
        self._idle("change the projector window")
        self.mirror = projector

    def take_shown(self):
        """The newest ``(frame_id, frame)`` any projector port showed, if not taken yet."""
        return self.shown.take()

    def camera_controls(self) -> tuple[float | None, float | None]:
        """The camera's (exposure_s, gain) as it stands (None where it does not say)."""
        camera = self._need_bench().camera
        return getattr(camera, "exposure_s", None), getattr(camera, "gain", None)

    def camera_pixel_format(self) -> str:
        """The camera's pixel format name (e.g. "Mono12"), "" where it has none."""
        return str(getattr(self._need_bench().camera, "pixel_format", "") or "")

    def camera_white_level(self) -> int:
        """The camera's white level: from its pixel format (Mono12: 4095), else the
        calibration's camera format."""
        digits = "".join(ch for ch in self.camera_pixel_format() if ch.isdigit())
        if digits:
            return 2 ** int(digits) - 1
        cal = self.calibration
        return cal.camera_format.saturation_level if cal is not None else 65535

    def snap(self, *, camera=None):
        """One camera frame under whatever the projector shows now (``CapturedFrame``)."""
        with self.lease("snap a frame", job="a snap", camera=camera) as lease:
            lease.camera.open()
            try:
                return lease.camera.capture()
            except DeviceError as exc:
                raise SacError(f"snap failed: {exc}") from None
            finally:
                lease.camera.close()

"""The lab model's live jobs (a part of ``LabModel``): live mode (the camera streaming while
the projector shows flood, black, the frame-id card or a focus target) and live confocal
video. Each holds a device lease (``model_devices``) until it is stopped.

Uses the model's ``calibration``, ``bench_spec``, ``rig_name``, ``focal_plane``,
``patterns``, ``_need_calibration``, ``projector_format`` and ``lease``.
"""

from __future__ import annotations

import numpy as np

from engine.geometry.plane_induced import FocalPlane


class LiveJobs:
    live = None  # the running LiveStream (live mode)
    live_confocal = None  # the running LiveConfocal

    def live_regions(self) -> list:
        """The camera's mirror regions: the calibration's, else the rig design's."""
        if self.calibration is not None:
            return [tuple(c.region_rc) for c in self.calibration.cameras]
        from engine.rigs.build import build_rig
        from engine.rigs.schema import load_rig

        rig = self.bench_spec.rig_path if self.bench_spec is not None else self.rig_name
        return [tuple(c.region_rc) for c in build_rig(load_rig(rig)).cameras]

    def live_mode_frame(self, kind: str) -> np.ndarray:
        """The projector frame of live mode ``kind`` (flood, black, card, focus-target)."""
        from engine.lab.framing import live_mode_frame

        shape, dtype = self.projector_format()
        from engine.base.frames import FrameFormat

        fmt = FrameFormat(shape[0], tuple(shape[1:3]), str(dtype))
        cal = self.calibration
        return live_mode_frame(kind, fmt, frame_id=cal.frame_id if cal is not None else None,
                          regions_rc=[tuple(p.region_rc) for p in cal.projectors] if cal else ())

    def _start_leased(self, job: str, build):
        """``build(lease)`` on a new device lease for ``job``; the lease is given back if it
        fails. Returns (what it built, the lease)."""
        lease = self.lease(f"start {job}", job=job)
        try:
            return build(lease), lease
        except BaseException:
            lease.release()
            raise

    def start_live(self, kind: str = "flood"):
        """Stream the camera while the projector shows ``kind``; holds the devices until
        ``stop_live`` (an acquisition or a snap is refused meanwhile)."""
        from engine.lab.framing import LiveStream

        def build(lease):
            stream = LiveStream(lease.projector, lease.camera, self.live_mode_frame(kind))
            stream.start()
            return stream

        self.live, self._live_lease = self._start_leased("live mode", build)
        return self.live

    def stop_live(self) -> None:
        stream, self.live = self.live, None
        if stream is not None:
            stream.stop()
            self._live_lease.release()

    def start_live_confocal(self, *, window_cycles: int, estimator: str = "differential",
                            focal_plane: FocalPlane | None = None):
        """Live confocal video of the adopted patterns on ``focal_plane`` (default: the
        model's), a sliding window of ``window_cycles`` whole cycles; holds the devices until
        ``stop_live_confocal`` (``engine.lab.live_confocal.LiveConfocal``)."""
        from engine.lab.live_confocal import LiveConfocal

        patterns = self.patterns()
        calibration = self._need_calibration()
        plane = self.focal_plane if focal_plane is None else focal_plane
        self.live_confocal, self._live_confocal_lease = self._start_leased(
            "live confocal", lambda lease: LiveConfocal(
                lease, calibration, patterns, window=int(window_cycles) * len(patterns),
                focal_plane=plane, estimator=estimator))
        return self.live_confocal

    def stop_live_confocal(self) -> None:
        live, self.live_confocal = self.live_confocal, None
        if live is not None:
            live.stop()
            self._live_confocal_lease.release()

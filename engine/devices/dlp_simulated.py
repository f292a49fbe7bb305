"""A DLP projector in pattern-sequence mode on the simulated bench, and a camera it triggers.

``show`` loads one packed 24-bit RGB frame per physical projector (see
``engine.projection.dlp``); every camera capture first pulses the trigger, which plays the
next bit-plane, as a DLP controller's trigger output drives a high-speed camera.
"""

from __future__ import annotations

import numpy as np

from engine.base.frames import check_frame
from engine.base.ports import CapturedFrame, DeviceError, Presented
from engine.projection.dlp import PLANES_PER_FRAME, bitplane_name, unpack_bitplanes


class SimulatedDLPProjector:
    """Plays the bit-planes of packed frames on a :class:`~engine.devices.simulated.SimulatedBench`.

    ``frame_shape`` is (count, rows, cols, 3) uint8: one 24-bit frame per physical projector.
    """

    def __init__(self, bench, *, order: str = "dlpc350"):
        fmt = bench.renderer.rig.projector_format
        self.frame_shape = (*fmt.array_shape, 3)
        self.frame_dtype = np.dtype(np.uint8)
        self.order = order
        self._on = np.iinfo(np.dtype(fmt.dtype)).max if np.dtype(fmt.dtype).kind in "ui" else 1.0
        self._dtype = np.dtype(fmt.dtype)
        self._bench = bench
        self._planes: np.ndarray | None = None
        self._ids: list[int] = []
        self._next = 0

    def open(self) -> None:
        pass

    def show(self, frame: np.ndarray, *, frame_id: int, plane_ids=None) -> Presented:
        """Load ``frame``; ``plane_ids`` are the frame ids of its bit-planes in play order
        (default ``frame_id``, ``frame_id + 1``, ...)."""
        check_frame(frame, shape=self.frame_shape, dtype=self.frame_dtype, what="DLP frame")
        self._planes = np.stack([unpack_bitplanes(f, order=self.order) for f in frame], axis=1)
        self._ids = list(plane_ids) if plane_ids is not None else \
            [int(frame_id) + k for k in range(PLANES_PER_FRAME)]
        self._next = 0
        return Presented(int(frame_id), 0.0)

    def trigger(self) -> int:
        """Play the next bit-plane; returns its index within the frame."""
        if self._planes is None or self._next >= min(PLANES_PER_FRAME, len(self._ids)):
            raise DeviceError("DLP: triggered past the last bit-plane of the loaded frame")
        k = self._next
        with self._bench.lock:
            self._bench.current_frame = (self._planes[k] * self._on).astype(self._dtype)
            self._bench.current_id = int(self._ids[k])
        self._next += 1
        return k

    def close(self) -> None:
        pass


class TriggeredCamera:
    """The simulated camera, exposed once per DLP bit-plane (the trigger comes first)."""

    def __init__(self, camera, dlp: SimulatedDLPProjector):
        self.camera, self.dlp = camera, dlp
        self.frame_shape = camera.frame_shape
        self.exposure_s = camera.exposure_s
        self.gain = camera.gain

    def open(self) -> None:
        self.camera.open()

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        k = self.dlp.trigger()
        captured = self.camera.capture(timeout_s=timeout_s)
        captured.meta["bitplane"] = bitplane_name(k, self.dlp.order)
        captured.meta["bitplane_index"] = k
        return captured

    def close(self) -> None:
        self.camera.close()

"""A live confocal session: patterns projected continuously, the window's image as video.

Trial ``t`` shows pattern ``t mod P`` of the plan (balanced blocks, ``engine.live.schedule``),
composed for the focal plane the session is aimed at; its camera frame goes into a
:class:`~engine.live.window.LiveAccumulator` over the last W trials. ``aim(focal_plane)``
re-aims the patterns and the camera-space plan at another plane (a ``FocalPlane``, tilt
included): the window starts again
there (the trials of the old plane are not of the new one). The last ``ring`` raw frames are
kept in memory and written to disk only on request (:meth:`LiveSession.save_ring`).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from engine.acquisition.frame_id import stamp_frame_id
from engine.base.frames import as_stack
from engine.base.plan import Step
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.live.camera_space import plan_camera_space
from engine.live.images import LiveImages, live_images
from engine.live.memory import check_live_memory
from engine.live.schedule import check_window, pattern_of_trial
from engine.live.window import LiveAccumulator, affine_response
from engine.patterns.sequence import PatternSequence
from engine.pipeline.frames import PlanFrames
from engine.calib.radiometric import camera_linearizer
from engine.projection.dlp import step_bitplane


@dataclass(frozen=True)
class RingFrame:
    """A raw camera frame kept by the ring: trial, pattern, time, focal plane and (DLP)
    bit-plane."""

    trial: int
    pattern: int
    time_s: float
    focal_plane: FocalPlane
    bitplane: str | None
    frames: np.ndarray


#: capture(projector_frame, trial=..., time_s=...) -> camera frames (count, rows, cols)
Capture = Callable[..., np.ndarray]


def port_capture(projector, camera, camera_format) -> Capture:
    """A :data:`Capture` through the two device ports: show the frame (its frame id is the
    trial's), capture, check the frame against the calibration's camera format."""
    def capture(projector_frame, *, trial: int, time_s: float) -> np.ndarray:
        projector.show(projector_frame, frame_id=trial % (2 ** 10))
        return as_stack(camera.capture().image, camera_format, what=f"trial {trial}")

    return capture


class LiveSession:
    """Runs trials one at a time and makes the live images on demand.

    Parameters
    ----------
    calibration : the rig's calibration (reference plane); patterns : the P patterns.
    capture : shows a projector frame and returns the camera frames it lit (the simulated
        bench renders its scene at ``time_s``; real devices show and capture).
    window : W, a multiple of P. rate_hz : trials per second (the trials' time stamps).
    bin_factor : camera-space binning (1 or 2). ring : raw frames kept in memory.
    dlp : a DLP bit-plane order when a DLP plays the patterns as bit-planes (recorded per trial).
    sums : "pattern" or "class" (:class:`~engine.live.window.LiveAccumulator`).
    """

    def __init__(self, calibration: Calibration, patterns: PatternSequence, capture: Capture, *,
                 window: int, focal_plane: FocalPlane = FocalPlane(), rate_hz: float = 100.0, bin_factor: int = 1,
                 ring: int = 0, estimator: str = "differential", dlp: str | None = None,
                 sums: str = "pattern"):
        if not rate_hz > 0:
            raise SacError(f"rate_hz={rate_hz} must be positive")
        if int(ring) < 0:
            raise SacError(f"ring={ring} must be >= 0 frames")
        self.calibration, self.patterns, self.capture = calibration, patterns, capture
        self.window = check_window(window, len(patterns))
        check_live_memory(calibration, patterns=len(patterns), window=self.window, ring=int(ring),
                          bin_factor=int(bin_factor), sums=sums)  # before any array exists
        self.rate_hz, self.bin_factor, self.estimator = float(rate_hz), int(bin_factor), estimator
        self.sums = sums
        self.dlp = None if dlp is None else {"order": dlp}
        self.ring: deque[RingFrame] = deque(maxlen=int(ring) or None) if ring else deque(maxlen=0)
        self.trial = 0
        self.update_s = 0.0   # time spent updating the sums (capture excluded)
        self.response = affine_response(calibration)
        self._linearize = None if self.response is not None else camera_linearizer(calibration)
        self.aim(focal_plane)

    def aim(self, focal_plane: FocalPlane) -> None:
        """Aim the patterns and the reconstruction at ``focal_plane`` (depth and tilt); the
        window starts again from the next trial."""
        self.focal_plane = focal_plane
        frames = PlanFrames(self.calibration, self.patterns, focal_plane=focal_plane)
        self._id_spec = frames.id_spec
        self._frames = [frames(Step(p, "trial", p, 0)) for p in range(len(self.patterns))]
        self.plan = plan_camera_space(frames.calibration, self.patterns,
                                      bin_factor=self.bin_factor)
        self.live = LiveAccumulator(self.plan, window=self.window, linearize=self._linearize,
                                    fill_fraction=self.patterns.fill, response=self.response,
                                    sums=self.sums)

    def projector_frame(self, trial: int) -> np.ndarray:
        frame = self._frames[pattern_of_trial(trial, len(self.patterns))]
        if self._id_spec is None:
            return frame
        frame = frame.copy()
        stamp_frame_id(frame, trial % (2 ** 10), self._id_spec)
        return frame

    def bitplane(self, trial: int) -> str | None:
        if self.dlp is None:
            return None
        return step_bitplane(self, Step(trial, "trial", trial, 0))["name"]

    def step(self) -> np.ndarray:
        """Run the next trial; returns its camera frames."""
        t = self.trial
        p = pattern_of_trial(t, len(self.patterns))
        time_s = t / self.rate_hz
        frames = np.asarray(self.capture(self.projector_frame(t), trial=t, time_s=time_s))
        start = time.perf_counter()
        # a capture returns a frame nobody writes into again: the window keeps it as it is
        self.live.add_trial(frames, p, keep=True)
        self.update_s += time.perf_counter() - start
        if self.ring.maxlen:
            self.ring.append(RingFrame(t, p, time_s, self.focal_plane, self.bitplane(t), frames.copy()))
        self.trial += 1
        return frames

    @property
    def window_full(self) -> bool:
        return self.live.trial_count >= self.window

    def images(self, *, sap: bool = True) -> LiveImages:
        return live_images(self.live, estimator=self.estimator, sap=sap)

    def save_ring(self, out: Path) -> Path:
        """Write the ring's frames (16-bit TIFF) and ``live.json`` describing each of them."""
        from engine.tiffio import write_tiff
        from engine.storage.atomic import write_json

        if not self.ring:
            raise SacError("the ring holds no frames (run trials with a ring > 0 first)")
        out = Path(out)
        (out / "frames").mkdir(parents=True, exist_ok=True)
        entries = []
        for item in self.ring:
            name = f"trial_{item.trial:07d}.tif"
            write_tiff(out / "frames" / name, item.frames[0] if item.frames.shape[0] == 1
                       else item.frames, axes="YX" if item.frames.shape[0] == 1 else "ZYX",
                       what="live ring frame")
            entries.append({"trial": item.trial, "pattern": item.pattern, "time_s": item.time_s,
                            **item.focal_plane.to_dict(), "bitplane": item.bitplane,
                            "file": f"frames/{name}"})
        return write_json(out / "live.json", {
            "schema": "sac-live-ring", "schema_version": 1, "window": self.window,
            "rate_hz": self.rate_hz, "pattern": self.patterns.params, "dlp": self.dlp,
            "calibration": self.calibration.to_dict(), "frames": entries}, what="live ring")

"""The listener that turns captured frames into confocal estimates."""

from __future__ import annotations

import numpy as np

from engine.base.plan import Step
from engine.calib.radiometric import camera_linearizer
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.patterns.sequence import PatternSequence
from engine.pipeline.frames import coaxial_probe_pattern, probed_cameras
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.rectify import plan_rectification, rectify
from engine.recon.stream import TrialStream


class ConfocalListener:
    """Feeds each captured step into rectification and the streaming accumulator.

    Parameters
    ----------
    calibration : the rig's calibration (at the reference plane).
    patterns : the pattern sequence the trials were lit with.
    focal_plane : the plan's focal plane (depth, tilt), the one the trials were composed for.
    probe_camera : the camera whose coaxial share the plan's coaxial step measures.
    workers : threads for rectification. 1 by default: OpenCV already spreads each warp over
        its own pool, and with two of our threads calling it some warps ran striped and others
        serially (the pool busy), and ``warpPerspective``'s result depends on that partition
        (1-2 pixels differed by ~1e-8 between two reconstructions of one session). One
        worker gives the same bytes every time.

    Attributes
    ----------
    accumulator : ConfocalAccumulator (every estimator, at any moment).
    floodlit_views, dark_views : (V, rows, cols) float32 copies of those steps' rectified views.
    last_views : the most recent step's rectified views (overwritten).
    """

    def __init__(self, calibration: Calibration, patterns: PatternSequence, *,
                 focal_plane: FocalPlane = FocalPlane(), workers: int = 1,
                 probe_camera: int | None = None):
        self.calibration = calibration.at_plane(focal_plane)
        self.focal_plane = focal_plane
        self.patterns = patterns
        self.plan = plan_rectification(self.calibration)
        self.accumulator = ConfocalAccumulator.for_calibration(
            # f from the masks as lit, per pixel (the nominal fill is only the design's aim),
            # leaving out each pixel's own tile
            self.calibration, camera_valid=self.plan.valid,
            fill_model=patterns.fill_model)
        self.stream = TrialStream(self.plan, self.accumulator, linearize=camera_linearizer(calibration),
                                  workers=workers)
        self.floodlit_views: np.ndarray | None = None
        self.dark_views: np.ndarray | None = None
        self.steps_seen = 0
        self.probe_camera = calibration.central_camera() if probe_camera is None else probe_camera

    @property
    def last_views(self) -> np.ndarray:
        return self.stream.views

    def on_frame(self, step: Step, frames: np.ndarray) -> None:
        """Add the camera frames (count, rows, cols) captured for ``step``."""
        if step.kind == "trial":
            lit, extract = self.patterns.trial(step.trial)
            self.stream.add_trial(frames, lit=lit, extract=extract)
        elif step.kind == "floodlit":
            self.floodlit_views = self.stream.add_floodlit(frames).copy()
        elif step.kind == "coaxial":
            views = ([self.probe_camera] if step.projector is None
                     else probed_cameras(self.calibration, step.projector))
            self.stream.add_coaxial_probe(frames, views=views)
        elif step.kind == "coaxial_pattern":
            self.stream.add_coaxial_pattern_probe(
                frames, coaxial_probe_pattern(self.patterns),
                views=probed_cameras(self.calibration, step.projector))
        elif step.kind == "dark":
            self.dark_views = self._rectify_only(frames)
        else:
            raise SacError(f"step {step.index}: unknown kind {step.kind!r}")
        self.steps_seen += 1

    def _rectify_only(self, frames: np.ndarray) -> np.ndarray:
        return rectify(frames, self.plan, linearize=self.stream.linearize)

    def close(self) -> None:
        self.stream.close()

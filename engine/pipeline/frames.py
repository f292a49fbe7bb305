"""Projector frames for the steps of an acquisition plan."""

from __future__ import annotations

import numpy as np

from engine.acquisition.frame_id import spec_from_calibration, stamp_frame_id
from engine.base.plan import Step
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.patterns.sequence import PatternSequence
from engine.pipeline.products import linear_light_codes
from engine.projection.compose import compose_projector_frame, warp_to_region


def probe_projectors(calibration: Calibration) -> tuple[int, ...]:
    """The virtual projectors some camera is coaxial with (one probe step each measures every
    coaxial camera's own share), in projector order."""
    return tuple(sorted({c.coaxial_with for c in calibration.cameras if c.coaxial_with is not None}))


def coaxial_probe_pattern(patterns: PatternSequence) -> np.ndarray:
    """(rows, cols) bool, what a coaxial pattern probe lights: trial 0's lit mask (tiles of the
    acquisition's own size, so the blur is measured on the edges that matter)."""
    return patterns.trial(0)[0]


def probed_cameras(calibration: Calibration, projector: int) -> list[int]:
    """The cameras coaxial with virtual projector ``projector`` (what its probe measures)."""
    if not 0 <= projector < len(calibration.projectors):
        raise SacError(f"coaxial probe of projector {projector}: the calibration has "
                       f"{len(calibration.projectors)} virtual projectors")
    cameras = [k for k, c in enumerate(calibration.cameras) if c.coaxial_with == projector]
    if not cameras:
        raise SacError(f"coaxial probe of projector {projector}: no camera is coaxial with it")
    return cameras


class PlanFrames:
    """``frame_for_step(step)``: the physical projector frame of a plan step.

    dark: all off; floodlit: every virtual projector fully on (inside its region); coaxial: only
    the step's projector on (a per-projector probe), or else the projector coaxial with
    ``probe_camera`` (default: the central camera); trial t:
    pattern t's lit image. Everything is
    composed for the plan's ``focal_plane`` (``Calibration.at_plane``) and stamped with the step's
    frame-id code when the rig has a frame-id patch, checked or not, so the recorded frames do
    not depend on the verification mode. This is the one place the code is stamped.
    """

    def __init__(self, calibration: Calibration, patterns: PatternSequence, *,
                 focal_plane: FocalPlane = FocalPlane(), probe_camera: int | None = None):
        self.calibration = calibration.at_plane(focal_plane)
        self.patterns = patterns
        self.id_spec = spec_from_calibration(calibration)
        self.probe_camera = calibration.central_camera() if probe_camera is None else probe_camera
        rows, cols = calibration.ref_shape_rc
        self._ones = np.ones((rows, cols), bool)
        self._buffer = np.zeros(calibration.projector_format.array_shape, calibration.projector_format.dtype)

    def lit_image(self, step: Step) -> np.ndarray:
        """What the step lights on the focal plane: the pattern (a matte keeps its values);
        a coaxial pattern probe, trial 0's lit mask."""
        if step.kind == "trial":
            return self.patterns.image(step.trial)
        if step.kind == "coaxial_pattern":
            return coaxial_probe_pattern(self.patterns).astype(np.float32)
        return self._ones

    def __call__(self, step: Step) -> np.ndarray:
        if step.kind == "dark":
            frame = np.zeros_like(self._buffer)
        elif step.kind in ("coaxial", "coaxial_pattern"):
            frame = np.zeros_like(self._buffer)
            coaxial = step.projector
            if coaxial is None:
                coaxial = self.calibration.cameras[self.probe_camera].coaxial_with
                if coaxial is None:
                    raise SacError(f"camera {self.probe_camera} has no coaxial projector to probe")
            probed_cameras(self.calibration, coaxial)  # refuses a projector without one
            device = self.calibration.projectors[coaxial]
            row0, col0, rows, cols = device.region_rc
            frame[device.physical_index, row0:row0 + rows, col0:col0 + cols] = \
                warp_to_region(self.lit_image(step), self.calibration, device)
        else:
            frame = compose_projector_frame(linear_light_codes(self.lit_image(step), self.calibration),
                                            self.calibration)
        if self.id_spec is not None:
            stamp_frame_id(frame, step.frame_id, self.id_spec)
        return frame

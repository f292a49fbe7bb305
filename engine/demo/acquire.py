"""Acquisitions of the demo on the simulated bench, in memory."""

from __future__ import annotations

import numpy as np

from engine.base.plan import Plan
from engine.devices.simulated import SimulatedRig
from engine.geometry.plane_induced import FocalPlane
from engine.patterns import generate
from engine.pipeline.frames import PlanFrames, probe_projectors
from engine.pipeline.listener import ConfocalListener, camera_linearizer
from engine.pipeline.run import run_in_memory
from engine.recon.rectify import plan_rectification, rectify


def confocal_run(rig: SimulatedRig, calibration, *, family: str, trials: int | None, tile_px: int,
                 margin_px: int, seed: int = 0, depth_mm: float = 0.0, fill: float = 0.5,
                 coaxial_probe: bool | str = False, tilt_deg=(0.0, 0.0), progress=None,
                 **options) -> ConfocalListener:
    """Floodlit step (and optionally the coaxial probe of the central camera, or with
    ``coaxial_probe="all"`` one per coaxial virtual projector, each with its pattern probe)
    plus ``trials``
    coded trials, fed to a fresh ``ConfocalListener``, focused on the plane ``depth_mm`` tilted
    by ``tilt_deg`` (rows, cols degrees); ``progress(done, total)`` after each step."""
    patterns = generate(family, shape_rc=calibration.ref_shape_rc, trials=trials, tile_px=tile_px,
                        margin_px=margin_px, fill=fill, seed=seed, **options)
    plan = Plan.for_patterns(patterns, focal_plane=FocalPlane(float(depth_mm), *map(float, tilt_deg)),
                             floodlit=True,
                             coaxial=probe_projectors(calibration) if coaxial_probe == "all"
                             else bool(coaxial_probe), coaxial_blur=coaxial_probe == "all")
    listener = ConfocalListener(calibration, patterns, focal_plane=plan.focal_plane)
    rig.camera.open()
    done = [0]

    def on_step(step, captured) -> None:
        done[0] += 1
        progress(done[0], len(plan))

    run_in_memory(rig.projector, rig.camera, plan,
                  PlanFrames(calibration, patterns, focal_plane=plan.focal_plane), listener,
                  on_step=on_step if progress else None)
    return listener


def views_under(rig: SimulatedRig, calibration, frame: np.ndarray, *, frame_id: int = 900_000) -> np.ndarray:
    """Rectified views (V, rows, cols) of the scene lit by one projector frame."""
    rig.camera.open()
    rig.projector.show(frame, frame_id=frame_id)
    image = rig.camera.capture().image
    return rectify(image, plan_rectification(calibration), linearize=camera_linearizer(calibration))


def single_projector_frame(calibration, k: int) -> np.ndarray:
    """Flood from virtual projector ``k`` only (side lighting with one projector)."""
    fmt = calibration.projector_format
    frame = np.zeros(fmt.array_shape, fmt.dtype)
    row0, col0, rows, cols = calibration.projectors[k].region_rc
    frame[calibration.projectors[k].physical_index, row0:row0 + rows, col0:col0 + cols] = fmt.max_value
    return frame

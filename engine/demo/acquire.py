"""Acquisitions of the demo on the simulated bench, in memory."""

from __future__ import annotations

import numpy as np

from engine.base.plan import Plan
from engine.devices.simulated import SimulatedBench
from engine.geometry.plane_induced import FocalPlane
from engine.patterns import generate
from engine.pipeline.frames import probe_projectors
from engine.calib.radiometric import camera_linearizer
from engine.pipeline.listener import ConfocalListener
from engine.pipeline.run import build_run, run_in_memory
from engine.recon.sap import views_at_plane


def confocal_run(bench: SimulatedBench, calibration, *, family: str, trials: int | None, tile_px: int,
                 margin_px: int, seed: int = 0, focal_plane: FocalPlane = FocalPlane(),
                 fill: float = 0.5, coaxial_probe: bool | str | tuple = False, progress=None,
                 **options) -> ConfocalListener:
    """Floodlit step (and optionally the coaxial probe of the central camera, or with
    ``coaxial_probe="all"`` one per coaxial virtual projector, or a tuple of virtual projectors,
    each with its pattern probe)
    plus ``trials`` coded trials, fed to a fresh ``ConfocalListener``, focused on
    ``focal_plane``; ``progress(done, total)`` after each step."""
    patterns = generate(family, shape_rc=calibration.ref_shape_rc, trials=trials, tile_px=tile_px,
                        margin_px=margin_px, fill=fill, seed=seed, **options)
    listed = probe_projectors(calibration) if coaxial_probe == "all" else (
        tuple(int(j) for j in coaxial_probe) if isinstance(coaxial_probe, tuple) else None)
    plan = Plan.for_patterns(patterns, focal_plane=focal_plane, floodlit=True,
                             coaxial=listed if listed is not None else bool(coaxial_probe),
                             coaxial_blur=listed is not None)
    run = build_run(plan, calibration, patterns=patterns)
    bench.camera.open()
    done = [0]

    def on_step(step, captured) -> None:
        done[0] += 1
        progress(done[0], len(plan))

    run_in_memory(bench.projector, bench.camera, plan, run.frames, run.listener,
                  on_step=on_step if progress else None)
    return run.listener


def views_under(bench: SimulatedBench, calibration, frame: np.ndarray, *, frame_id: int = 900_000,
                focal_plane: FocalPlane = FocalPlane()) -> np.ndarray:
    """Views (V, rows, cols) of ``focal_plane`` in the scene lit by one projector frame."""
    bench.camera.open()
    bench.projector.show(frame, frame_id=frame_id)
    image = bench.camera.capture().image
    return views_at_plane(image, calibration, focal_plane,
                          linearize=camera_linearizer(calibration))[0]


def single_projector_frame(calibration, k: int) -> np.ndarray:
    """Flood from virtual projector ``k`` only (side lighting with one projector)."""
    fmt = calibration.projector_format
    frame = np.zeros(fmt.array_shape, fmt.dtype)
    row0, col0, rows, cols = calibration.projectors[k].region_rc
    frame[calibration.projectors[k].physical_index, row0:row0 + rows, col0:col0 + cols] = fmt.max_value
    return frame

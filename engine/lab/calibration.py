"""The calibration wizard's engine side: run ``engine.calib.procedure`` step by step on the
simulated bench, and the per-device error table of any calibration."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.calib.io import save_calibration  # noqa: F401  (the wizard saves through the lab)
from engine.calib.detections import overlay as detection_overlay  # noqa: F401  (the wizard's picture)


def station_live_picture(frame: np.ndarray, *, white_level: int,
                         max_side_px: int = 420) -> np.ndarray:
    """(rows, cols, 3) uint8 RGB: a camera frame as the wizard streams it while the operator
    places the screen or board: grey from 0 to the camera's ``white_level`` (fixed levels, so
    that exposure reads true), clipped pixels red, the longer side at most ``max_side_px``.

    frame : (rows, cols) or (count, rows, cols) camera codes (the first device is shown).
    """
    from engine.lab.framing import clipped_overlay
    from engine.lab.live import display_frame

    grey = display_frame(frame, max_side_px=4 * max_side_px)  # a strided view: cheap
    scale = min(1.0, max_side_px / max(grey.shape))
    if scale < 1.0:
        grey = cv2.resize(np.ascontiguousarray(grey), None, fx=scale, fy=scale,
                          interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(clipped_overlay(grey, white_level=white_level))


@dataclass(frozen=True)
class ProcedureResult:
    """A measured calibration, the procedure's steps as they were announced, and (on the
    simulated bench) its figures against the simulator's truth
    (``engine.calib.procedure.compare_with_truth``)."""

    calibration: Calibration
    steps: tuple[str, ...]
    versus_truth: dict | None


def run_procedure(rig_name: str, *, seed: int = 0, depths_mm=(40.0, 80.0),
                  radiometry: bool = True, on_step=None, procedure=None, devices=None,
                  ask=None, settle_s: float = 0.0, review=None) -> ProcedureResult:
    """Measure ``rig_name``'s calibration (tens of seconds: run it on a worker).
    ``on_step(message)`` is told of each step as it starts (any thread).

    On the simulated bench by default; with ``devices`` = (projector, camera) of a real bench
    the operator is asked through ``ask(surface, depth_mm, instruction)`` (blocking until the
    screen or board is in place, ``engine.bench.stations``), each frame gets ``settle_s``
    before its capture, and nothing is compared with a truth. ``review(detections) -> bool``
    (any thread; ``engine.calib.detections.StationDetections``) is shown what each station's
    captures detected and accepts them (True) or has the station taken again (False).
    ``procedure`` replaces ``engine.calib.procedure.calibrate`` (same signature), e.g. a
    faster stand-in in GUI tests.
    """
    from engine.calib import procedure as proc
    from engine.devices.sim_stations import simulated_stations
    from engine.sim.truth import calibration_from_truth

    steps: list[str] = []

    def say(message: str) -> None:
        steps.append(str(message))
        if on_step is not None:
            on_step(str(message))

    layout = proc.layout_of_rig(rig_name)
    calibrate = procedure or proc.calibrate
    if devices is not None:
        from engine.bench.stations import operator_stations

        if ask is None:
            raise SacError("measuring on real devices needs an operator (ask=...)")
        stations = operator_stations(*devices, ask, settle_s=settle_s, frame_id=layout.frame_id,
                                     review=review)
        try:
            calibration = calibrate(stations, layout, depths_mm=depths_mm, radiometry=radiometry,
                                    progress=say)
        finally:
            stations.close()
        return ProcedureResult(calibration, tuple(steps), None)
    from engine.bench.frame_check import checked_stations

    stations = checked_stations(simulated_stations(rig_name, seed=seed), layout.frame_id)
    if review is not None:
        stations.review = review
    calibration = calibrate(stations, layout, depths_mm=depths_mm, radiometry=radiometry,
                            progress=say)
    truth = calibration_from_truth(stations.geometry)
    return ProcedureResult(calibration, tuple(steps), proc.compare_with_truth(calibration, truth))


def device_errors(calibration: Calibration, *, versus_truth: dict | None = None) -> list[tuple]:
    """Rows ``(device, mean_ref_px, max_ref_px, vs_truth_mean_ref_px)`` for every virtual
    device, in the calibration's order; None where a figure is not recorded (the simulator's
    truth records no fit errors)."""
    against = (versus_truth or {}).get("devices", {})
    rows = []
    for device in calibration.projectors + calibration.cameras:
        fit = calibration.errors.get(device.name, {})
        fit = fit if isinstance(fit, dict) else {}
        rows.append((device.name, fit.get("mean_ref_px"), fit.get("max_ref_px"),
                     against.get(device.name, {}).get("mean_ref_px")))
    return rows


def figure_lines(calibration: Calibration) -> list[str]:
    """The calibration's other recorded figures (coaxial map, parallax, radiometry, ...)."""
    devices = {d.name for d in calibration.projectors + calibration.cameras}
    lines = []
    for name, value in calibration.errors.items():
        if name in devices:
            continue
        if isinstance(value, dict):
            parts = [f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in value.items() if isinstance(v, (int, float, str))]
            lines.append(f"{name}: {', '.join(parts)}")
        else:
            lines.append(f"{name}: {value}")
    return lines

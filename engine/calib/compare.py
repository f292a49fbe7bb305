"""A measured calibration against another, e.g. the simulator's truth (tests, ``sac calibrate``
on the simulated bench, the lab's wizard)."""

from __future__ import annotations

import numpy as np

from engine.calib.structure import Calibration


def compare_with_truth(measured: Calibration, truth: Calibration, *, depth_mm: float = 50.0) -> dict:
    """Figures of a measured calibration against another (the simulator's truth).

    Returns ``{"devices": {name: {"mean_ref_px", "max_ref_px", "iou"}}, "mean_ref_px",
    "max_ref_px", "min_iou", "parallax_rel_err", "focal_distance_mm"}``: the parallax error is
    the largest |shift_meas - shift_true| over the devices at ``depth_mm`` relative to the
    largest true shift.
    """
    from engine.calib.geometric import compare_homographies
    from engine.calib.regions import region_iou

    devices = {}
    for m, t in zip(measured.projectors + measured.cameras, truth.projectors + truth.cameras):
        cmp = compare_homographies(m.frame_from_ref, t.frame_from_ref, ref_shape_rc=truth.ref_shape_rc)
        devices[t.name] = {"mean_ref_px": cmp["mean_ref_px"], "max_ref_px": cmp["max_ref_px"],
                           "orientation_agrees": cmp["orientation_agrees"],
                           "iou": region_iou(m.region_rc, t.region_rc)}
    shift_m = np.array([measured.parallax_shift_px(d, depth_mm) for d in measured.projectors])
    shift_t = np.array([truth.parallax_shift_px(d, depth_mm) for d in truth.projectors])
    rel = float(np.linalg.norm(shift_m - shift_t, axis=1).max() / np.linalg.norm(shift_t, axis=1).max())
    return {"devices": devices,
            "mean_ref_px": float(np.mean([d["mean_ref_px"] for d in devices.values()])),
            "max_ref_px": float(np.max([d["max_ref_px"] for d in devices.values()])),
            "min_iou": float(np.min([d["iou"] for d in devices.values()])),
            "parallax_rel_err": rel, "parallax_depth_mm": depth_mm,
            "focal_distance_mm": [measured.focal_distance_mm, truth.focal_distance_mm]}

"""Refocusing geometry against the simulator's truth: translation-only vs exact homographies.

For each rig and depth (and tilt), every virtual device's homography of the focal plane from
``Calibration.at_depth`` is compared with the true projection of that plane: reference pixels
x on a grid are cast from the reference viewpoint onto the true (tilted) plane, projected by
the device's true pinhole, and mapped back through the calibration's homography. The error is
the largest distance in reference pixels over devices and grid points. "translation" is the
plane + parallax model with every centre on one aperture plane (heights dropped).

With ``--measured`` the calibration is also measured from images (``sac calibrate``'s
procedure on the simulated bench: per-device centres and heights fitted to the homologies
between projector 0's Gray code seen by every camera at the further depths,
``engine.calib.heights``) and compared the same way, beside the translation-only fit of the same images; its
error at depth 0 is that of the measured reference homographies themselves.

    PYTHONPATH=. python bench/bench_geometry.py [--rigs curved,demo] [--tilt 0,5] [--measured [--phase-steps 4]]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from engine.geometry.homography import apply_homography
from engine.geometry.plane_induced import FocalPlane
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.truth import calibration_from_truth

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import cpu_model  # noqa: E402  (bench/timing.py)


def true_frame_points(rig, truth, ref_cr, *, depth_mm, tilt_rows_deg=0.0, tilt_cols_deg=0.0):
    """Where device ``truth`` sees the focal plane's point that the reference viewpoint sees
    through reference pixel ``ref_cr`` (P, 2): true frame pixels (P, 2)."""
    ref = rig.reference
    rows, cols = ref.shape_rc
    q = ref.world_points(ref_cr)  # on the reference plane
    origin = np.asarray(rig.aperture_center_mm, float)
    towards = -np.asarray(ref.normal, float)  # reference plane -> devices
    pivot = ref.world_points(np.array([(cols - 1) / 2.0, (rows - 1) / 2.0]))
    tc, tr = np.tan(np.deg2rad(tilt_cols_deg)), np.tan(np.deg2rad(tilt_rows_deg))
    # plane: height(X) = depth + tc * (col - pc) mm + tr * (row - pr) mm, height along `towards`
    n = towards - tc * np.asarray(ref.col_axis, float) - tr * np.asarray(ref.row_axis, float)
    e = float(n @ (pivot + depth_mm * towards))
    d = q - origin
    t = (e - origin @ n) / (d @ n)
    world = origin + t[:, None] * d
    return truth.device.project(world)[0]


def flattened(calibration):
    """The same calibration with every height dropped: translation-only plane + parallax."""
    return replace(calibration, projectors=tuple(replace(d, height_mm=None) for d in calibration.projectors),
                   cameras=tuple(replace(d, height_mm=None) for d in calibration.cameras))


def translation_only(measured):
    """The measured calibration as plane + parallax alone would have left it: the
    translation-only fit's aperture positions, no heights (``calibrate(fit_heights=False)``)."""
    apertures = np.asarray(measured.errors["parallax"]["translation_aperture_ref_px"], float)
    move = lambda devices: tuple(replace(d, aperture_ref_px=apertures[k], height_mm=None)
                                 for k, d in enumerate(devices))
    return replace(measured, projectors=move(measured.projectors), cameras=move(measured.cameras))


def max_error_ref_px(rig, calibration, *, depth_mm, tilt_rows_deg=0.0, tilt_cols_deg=0.0, step=16):
    rows, cols = rig.reference.shape_rc
    cc, rr = np.meshgrid(np.arange(0, cols, step, float), np.arange(0, rows, step, float))
    pts = np.stack([cc.ravel(), rr.ravel()], axis=-1)
    at = calibration.at_plane(FocalPlane(depth_mm, tilt_rows_deg, tilt_cols_deg))
    worst = 0.0
    truths = rig.projectors + rig.cameras
    for truth, dev in zip(truths, at.projectors + at.cameras):
        seen = true_frame_points(rig, truth, pts, depth_mm=depth_mm, tilt_rows_deg=tilt_rows_deg,
                                 tilt_cols_deg=tilt_cols_deg)
        back = apply_homography(np.linalg.inv(dev.frame_from_ref), seen)
        worst = max(worst, float(np.abs(np.linalg.norm(back - pts, axis=-1)).max()))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rigs", default="curved,demo")
    ap.add_argument("--depths", default="-80,-40,0,40,80")
    ap.add_argument("--tilt", default="0,0", help="tilt_rows_deg,tilt_cols_deg")
    ap.add_argument("--measured", action="store_true", help="also a calibration measured from images")
    ap.add_argument("--phase-steps", type=int, default=0,
                    help="the measured calibration's phase-shift steps (0: Gray codes alone)")
    args = ap.parse_args()
    tilt_r, tilt_c = (float(v) for v in args.tilt.split(","))
    print(f"CPU: {cpu_model()}")
    print(f"tilt rows {tilt_r:g} deg, cols {tilt_c:g} deg; max error over devices and a 16 px grid, ref px")
    for name in args.rigs.split(","):
        rig = build_rig(load_rig(name))
        cal = calibration_from_truth(rig)
        heights = np.array([cal.center_px(d)[2] * cal.ref_px_mm for d in cal.projectors])
        print(f"{name}: device heights {heights.min():.1f}..{heights.max():.1f} mm")
        measured = None
        if args.measured:
            from engine.calib.procedure import calibrate, layout_of_rig
            from engine.devices.sim_stations import simulated_stations

            measured = calibrate(simulated_stations(name), layout_of_rig(name), radiometry=False,
                                 phase_steps=args.phase_steps)
            # the translation-only fit of the same images (every centre on one aperture plane)
            measured_flat = translation_only(measured)
            mh = np.array([measured.center_px(d)[2] * measured.ref_px_mm for d in measured.cameras])
            th = np.array([cal.center_px(d)[2] * cal.ref_px_mm for d in cal.cameras])
            fit = measured.errors["parallax"].get("heights", {})
            print(f"  measured heights: error {np.abs(mh - th).max():.2f} mm at most, relative "
                  f"{np.abs((mh - mh.mean()) - (th - th.mean())).max():.2f} mm; spread kept "
                  f"{fit.get('shrink', 0.0):.3f} (0: one aperture plane) of the fitted std "
                  f"{np.std(fit.get('raw_heights_mm', [0.0])):.1f} mm (true {np.std(th):.1f})")
        for depth in (float(v) for v in args.depths.split(",")):
            kw = dict(depth_mm=depth, tilt_rows_deg=tilt_r, tilt_cols_deg=tilt_c)
            exact = max_error_ref_px(rig, cal, **kw)
            trans = max_error_ref_px(rig, flattened(cal), **kw)
            line = f"  depth {depth:+6.1f} mm: truth translation-only {trans:8.4f}   truth exact {exact:8.5f}"
            if measured is not None:
                line += (f"   measured exact {max_error_ref_px(rig, measured, **kw):7.4f}"
                         f"   measured translation-only {max_error_ref_px(rig, measured_flat, **kw):7.4f}")
            print(line)


if __name__ == "__main__":
    main()

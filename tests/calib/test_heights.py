"""Per-device heights from the homologies between views at further depths (engine.calib.heights),
on views computed from the simulator's true geometry: the curved rig's heights come back, a
common projective registration error is not read as heights, a flat rig stays one plane.
(The measured calibration end to end: ``bench/bench_geometry.py --measured``.)"""

import numpy as np

from engine.calib.heights import _perspective, fit_centres
from engine.geometry.homography import apply_homography
from engine.geometry.plane_induced import FocalPlane, ref_from_plane_view
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.truth import calibration_from_truth


def _views(rig_name, *, perspective, noise_px, seed=0, depths_mm=(40.0, 80.0)):
    """(data, truth centres px, calibration): where camera 0 and camera k see the plane."""
    cal = calibration_from_truth(build_rig(load_rig(rig_name)))
    centres = np.array([cal.center_px(d) for d in cal.cameras])
    c_ref = np.mean([cal.center_px(p) for p in cal.projectors], axis=0)
    centre = (np.array(cal.ref_shape_rc[::-1], float) - 1) / 2
    grid = np.stack(np.meshgrid(np.arange(0.0, 256, 51), np.arange(0.0, 256, 51)), -1).reshape(-1, 2)
    rng = np.random.default_rng(seed)
    dev, dep, x0s, xks = [], [], [], []
    for d in depths_mm:
        n, e = FocalPlane(d).plane_px(ref_px_mm=cal.ref_px_mm, ref_shape_rc=cal.ref_shape_rc)
        H0 = ref_from_plane_view(centres[0], c_ref, n, e)
        for k, C in enumerate(centres):
            x = apply_homography(np.linalg.inv(ref_from_plane_view(C, c_ref, n, e)), grid)
            # the registration error conjugates both views' reference coordinates
            x0 = _perspective(np.asarray(perspective), apply_homography(H0, x), centre, inverse=True)
            x0s.append(x0 + rng.normal(0, noise_px, x0.shape))
            xks.append(_perspective(np.asarray(perspective), grid, centre, inverse=True))
            dev.append(np.full(len(grid), k))
            dep.append(np.full(len(grid), d / cal.ref_px_mm))
    data = tuple(np.concatenate(a) for a in (dev, dep, x0s, xks))
    return data, centres, cal, centre


def test_curved_heights_come_back_through_a_registration_error():
    perspective = (-7e-6, 1.5e-6)  # about what the board's fit leaves on the demo bench
    data, centres, cal, centre = _views("curved", perspective=perspective, noise_px=0.05)
    offsets = centres[:, :2] - centres[:, :2].mean(axis=0)
    fit = fit_centres(*data, init_cr=offsets + centre, height_px=cal.focal_distance_mm / cal.ref_px_mm,
                      centre_cr=centre, height_noise_px=10.0 / cal.ref_px_mm)
    heights_mm = fit.raw_heights_px * cal.ref_px_mm
    true_mm = centres[:, 2] * cal.ref_px_mm
    # the heights spread 1116..1193 mm; relative heights come back to ~1-3 mm (0.05 px noise), the common one
    # (the curvature of the shifts with depth alone) to a few mm. Measured (scripts/threshold-figures,
    # seed offsets 0-5): relative 1.04-3.15 mm, limit 5 (1.59x; was 4, 1.27x); common 0.32-0.77 mm
    # (19x); perspective within 5.5e-7 (1.8x). The shrinkage is 1 - (10 mm)^2 / var(heights), physics of
    # the rig's spread, not of the draw: 0.807-0.815 here, 0 for a flat rig; > 0.5 is 1.6x (was
    # > 0.8: 1.01x). The rms residual is the noise put in, 0.05 px per axis: 0.0707 px, measured 0.0694-0.0708;
    # limit 0.11 (1.55x; was 0.08, 1.13x)
    rel = (heights_mm - heights_mm.mean()) - (true_mm - true_mm.mean())
    assert np.abs(rel).max() < 5.0, rel
    assert abs(heights_mm.mean() - true_mm.mean()) < 15.0
    assert fit.shrink > 0.5 and not fit.flat
    np.testing.assert_allclose(fit.perspective, perspective, atol=1e-6)
    assert fit.rms_px < 0.11  # the noise put in (see above): measured 0.0694-0.0708


def test_flat_rig_keeps_one_aperture_plane():
    data, centres, cal, centre = _views("demo", perspective=(-3e-6, 2e-6), noise_px=0.05)
    offsets = centres[:, :2] - centres[:, :2].mean(axis=0)
    fit = fit_centres(*data, init_cr=offsets + centre, height_px=cal.focal_distance_mm / cal.ref_px_mm,
                      centre_cr=centre, height_noise_px=10.0 / cal.ref_px_mm)
    assert fit.flat and np.ptp(fit.centres_px[:, 2]) == 0.0  # exact by construction: one plane's height

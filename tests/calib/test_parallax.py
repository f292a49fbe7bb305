"""Plane + parallax on synthetic geometry: devices on a plane parallel to the reference plane."""

import numpy as np
import pytest

from engine.calib.parallax import fit_plane_parallax, parallax_from_displacements, views_of_target
from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError
from engine.geometry.homography import device_from_plane
from engine.geometry.pinhole import PinholeDevice, intrinsics_from_fov, look_at
from engine.geometry.reference_plane import ReferencePlane

Z_MM = 520.0
REF = ReferencePlane(center_mm=np.array([0.0, 0.0, Z_MM]), col_axis=np.array([1.0, 0, 0]),
                     row_axis=np.array([0, 1.0, 0]), shape_rc=(200, 300), px_mm=0.4)
POINTS = np.stack(np.meshgrid(np.linspace(20, 280, 5), np.linspace(20, 180, 4)), -1).reshape(-1, 2)


def _devices():
    """Six devices on the plane z = 0, aimed at the vergence point; two seen in mirrors."""
    K = intrinsics_from_fov(size_rc=(240, 320), fov_deg=25.0)
    centres = [(-90, -40), (0, -55), (85, -35), (-70, 50), (15, 60), (95, 45)]
    devices = []
    for k, (x, y) in enumerate(centres):
        eye = np.array([x, y, 0.0])
        R = look_at(eye=eye, target=REF.center_mm)
        if k in (1, 4):  # mirrored: an improper rotation, image flipped left-right
            R = np.diag([-1.0, 1.0, 1.0]) @ R
        devices.append(PinholeDevice.at(K=K, R=R, center_mm=eye, size_rc=(240, 320), name=f"d{k}"))
    return devices


def _homographies(devices, plane):
    return np.array([device_from_plane(d, origin_mm=plane.origin_mm,
                                       col_axis_mm=plane.px_mm * plane.col_axis,
                                       row_axis_mm=plane.px_mm * plane.row_axis) for d in devices])


def _truth(devices, reference):
    feet = np.array([REF.plane_coords(d.center_mm)[0] for d in devices])
    return feet, feet - feet[reference].mean(axis=0)


def test_two_depths_recover_apertures_and_focal_distance():
    devices = _devices()
    assert sum(d.is_mirrored for d in devices) == 2
    H0 = _homographies(devices, REF)
    depths = [40.0, 90.0]
    Hd = np.array([_homographies(devices, REF.shifted(d)) for d in depths])
    reference = [0, 2, 3, 5]  # the "projectors"
    fit = fit_plane_parallax(H0, Hd, depths, points_cr=POINTS, reference=reference)
    feet, offsets = _truth(devices, reference)
    # noise-free views: exact by construction, measured 520.0 mm and offsets / feet within 8e-13
    # px, the third depth's parallax within 2e-13 px (the 0.1-2 % limits are the noisy test's)
    assert fit.focal_distance_mm == pytest.approx(Z_MM, rel=1e-3)
    scale = np.linalg.norm(offsets, axis=1).max()
    assert np.abs(fit.offsets_px - offsets).max() < 0.01 * scale
    assert np.abs(fit.aperture_ref_px - feet).max() < 0.01 * scale
    # noise-free synthetic views: exact up to float64 rounding (by construction)
    assert fit.residual_px < 1e-6 and fit.rank1_ratio < 1e-6
    # refocusing through the calibration structure predicts a third depth's parallax
    fmt = FrameFormat(1, (240, 320), "uint8")
    devs = tuple(VirtualDevice(f"d{k}", 0, (0, 0, 240, 320), H0[k], fit.aperture_ref_px[k])
                 for k in range(len(devices)))
    calib = Calibration("synthetic", REF.shape_rc, REF.px_mm, fit.focal_distance_mm,
                        tuple(devs[k] for k in reference), devs, fmt, fmt)
    d3 = 150.0
    seen = views_of_target(np.linalg.inv(H0), _homographies(devices, REF.shifted(d3))[None], POINTS)[0]
    observed = (seen - seen[reference].mean(axis=0)).mean(axis=1)
    predicted = np.array([calib.parallax_shift_px(dev, d3) for dev in devs])
    assert np.abs(predicted - observed).max() < 0.02 * np.abs(observed).max()  # exact, as above


def test_noisy_displacements_still_within_one_percent():
    devices = _devices()
    feet, offsets = _truth(devices, list(range(6)))
    # displacements alone fix Z only through the curvature of mu(d) = d / (Z - d): the
    # depths must span a good part of Z for 1% (at 30-100 mm of 520 a 0.03 px noise gives 1.4%)
    depths = np.array([60.0, 160.0, 260.0])
    mu = depths / (Z_MM - depths)
    disp = -mu[:, None, None] * offsets[None]
    rng = np.random.default_rng(2)
    noisy = disp + rng.normal(0, 0.03, disp.shape)  # 0.03 px of measurement noise
    fit = parallax_from_displacements(noisy, depths)
    assert np.abs(fit.offsets_px - offsets).max() < 0.01 * np.linalg.norm(offsets, axis=1).max()
    # measured (the suite's draw): offsets within 0.63 px of 2.64 (4.2x), Z 519.3 mm (0.13 %:
    # 7.5x); the residual is the noise (0.03 px) over 23 of 36 degrees of freedom, expected rms
    # 0.024, measured 0.0193: 0.01-0.045 is 1.9x / 2.3x (was 0.03 +- 50 %: 1.29x below)
    assert fit.focal_distance_mm == pytest.approx(Z_MM, rel=0.01)
    assert 0.01 < fit.residual_px < 0.045


def test_single_depth_needs_the_focal_distance():
    devices = _devices()
    _, offsets = _truth(devices, list(range(6)))
    disp = -(50.0 / (Z_MM - 50.0)) * offsets[None]
    with pytest.raises(SacError, match="single target depth"):
        parallax_from_displacements(disp, [50.0])
    fit = parallax_from_displacements(disp, [50.0], focal_distance_mm=Z_MM)
    # noise-free: exact up to float64 rounding (by construction)
    np.testing.assert_allclose(fit.offsets_px, offsets, atol=1e-9)
    # a wrong Z scales every offset by the wrong mu: refocusing would be off accordingly
    wrong = parallax_from_displacements(disp, [50.0], focal_distance_mm=2 * Z_MM)
    ratio = (50.0 / (Z_MM - 50.0)) / (50.0 / (2 * Z_MM - 50.0))
    # noise-free: exact up to float64 rounding (by construction)
    np.testing.assert_allclose(wrong.offsets_px, offsets * ratio, rtol=1e-9)


def test_single_depth_on_the_reference_grid_gives_focal_distance():
    devices = _devices()
    H0 = _homographies(devices, REF)
    Hd = _homographies(devices, REF.shifted(60.0))[None]
    fit = fit_plane_parallax(H0, Hd, [60.0], points_cr=POINTS)
    feet, offsets = _truth(devices, list(range(6)))
    # noise-free: exact up to float64 rounding (by construction)
    assert fit.focal_distance_mm == pytest.approx(Z_MM, rel=1e-6)
    np.testing.assert_allclose(fit.aperture_ref_px, feet, atol=1e-6)


def test_bad_depths_refused():
    with pytest.raises(SacError, match="non-zero depths"):
        parallax_from_displacements(np.ones((2, 3, 2)), [0.0, 10.0])
    with pytest.raises(SacError, match="one row per depth"):
        parallax_from_displacements(np.ones((2, 3, 2)), [10.0])

"""Robust homography fits: accuracy with noise and outliers, mirrored maps, refusals."""

import numpy as np
import pytest

from engine.calib.homography_fit import fit_homography, normalized_condition
from engine.errors import SacError
from engine.geometry.homography import apply_homography

TRUE = {
    "plain": np.array([[1.2, 0.1, 30.0], [-0.05, 0.9, 12.0], [2e-4, -1e-4, 1.0]]),
    # a device seen in a mirror: columns reversed, det < 0
    "mirrored": np.array([[-1.1, 0.08, 900.0], [0.03, 1.05, -20.0], [-1e-4, 3e-5, 1.0]]),
}


def _points(n, rng):
    return rng.uniform([0, 0], [640, 480], size=(n, 2))


@pytest.mark.parametrize("kind", ["plain", "mirrored"])
def test_recovers_homography_through_noise_and_outliers(kind):
    rng = np.random.default_rng(7)
    H = TRUE[kind]
    src = _points(400, rng)
    dst = apply_homography(H, src) + rng.normal(0, 0.3, (400, 2))
    bad = rng.random(400) < 0.3
    dst[bad] += rng.uniform(-80, 80, (bad.sum(), 2))
    fit = fit_homography(src, dst, ransac_px=1.5, name=kind)
    grid = np.stack(np.meshgrid(np.linspace(0, 640, 9), np.linspace(0, 480, 7)), -1).reshape(-1, 2)
    # about the noise sigma (0.3 px) even at the corners: measured 0.137 / 0.208 px (plain /
    # mirrored, the suite's draw; scripts/threshold-figures): 0.32 is 1.54x (was 0.3, 1.44x)
    assert np.abs(apply_homography(fit.H, grid) - apply_homography(H, grid)).max() < 0.32
    assert fit.orientation == (-1 if kind == "mirrored" else 1)
    # outliers moved by up to 80 px are rejected; the few that landed within 1.5 px are not
    # (measured 0.0 and 1.0)
    assert np.mean(fit.inliers[bad]) < 0.05 and np.mean(fit.inliers[~bad]) > 0.98
    # isotropic Gaussian noise sigma 0.3: mean |e| = sigma sqrt(pi/2) = 0.376
    assert fit.mean_error_px == pytest.approx(0.376, rel=0.12)
    # the inliers are the points within ransac_px = 1.5 of RANSAC's model, by construction (the
    # refit moves them little): measured 1.10 / 1.14 px
    assert fit.max_error_px <= 1.5
    assert fit.summary()["orientation"] == fit.orientation


def test_too_few_points_refused():
    src = np.array([[0, 0], [10, 0], [0, 10], [10, 10.0]])
    with pytest.raises(SacError, match="proj3: refused, too few points \\(4; need at least 6\\)"):
        fit_homography(src, src, name="proj3")


def test_collinear_points_refused():
    t = np.linspace(0, 100, 20)
    src = np.stack([t, 2 * t + 1], axis=1)
    with pytest.raises(SacError, match="source points are \\(nearly\\) collinear"):
        fit_homography(src, src + 5)


def test_ill_conditioned_refused():
    rng = np.random.default_rng(3)
    src = _points(50, rng)
    squash = np.array([[1.0, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 1.0]])  # rows squashed 100x
    dst = apply_homography(squash, src)
    # the normalised condition number is the squash ratio itself (about 100): measured 100.0,
    # exact by construction; the default limit 1e3 is 10x over it
    assert normalized_condition(squash, src, dst) == pytest.approx(100, rel=0.5)
    with pytest.raises(SacError, match="ill-conditioned"):
        fit_homography(src, dst, max_condition=20)
    assert fit_homography(src, dst).condition < 1e3


def test_horizon_through_data_refused():
    rng = np.random.default_rng(4)
    src = _points(60, rng)
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0 / 320.0, 0.0, -1.0]])  # w = 0 at col 320
    dst = apply_homography(H, src)
    keep = np.abs(dst).max(axis=1) < 1e5
    with pytest.raises(SacError, match="horizon crosses"):
        fit_homography(src[keep], dst[keep], ransac_px=5.0)


def test_mostly_outliers_refused():
    rng = np.random.default_rng(5)
    src = _points(100, rng)
    dst = rng.uniform(0, 500, (100, 2))
    with pytest.raises(SacError, match="refused"):
        fit_homography(src, dst, ransac_px=1.0, name="cam2")

"""The pure parts of the sweep: depth parsing, the sub-step peak and its confidence, the
pooled band width, on synthetic profiles whose answers are known."""

import numpy as np
import pytest

from engine.errors import SacError
from engine.sweep.band import measured_band
from engine.sweep.depth_map import parabola_offset, peak_depth
from engine.sweep.depths import parse_depths


def test_parse_depths_includes_the_end_on_the_grid():
    assert parse_depths("-2:2:1").tolist() == [-2, -1, 0, 1, 2]
    np.testing.assert_allclose(parse_depths("0:0.9:0.3"), [0, 0.3, 0.6, 0.9])
    np.testing.assert_allclose(parse_depths("0:1:0.3"), [0, 0.3, 0.6, 0.9])
    with pytest.raises(SacError, match="focal distance"):
        parse_depths("0:100:10", focal_distance_mm=100.0)


def test_parabola_vertex_is_exact_for_a_parabola():
    true = np.array([-0.5, -0.3, 0.0, 0.2, 0.45])
    y = lambda x: 1.0 - 0.3 * (x - true) ** 2  # noqa: E731
    # exact by construction for a parabola: only float64 rounding is left
    np.testing.assert_allclose(parabola_offset(y(-1.0), y(0.0), y(1.0)), true, atol=1e-12)


def _profiles(true_mm, depths, width_mm):
    """(K, 1, P) triangle-free smooth peaks: a Gaussian of FWHM ``width_mm`` at each true depth."""
    sigma = width_mm / 2.3548
    return np.exp(-0.5 * ((depths[:, None] - true_mm[None]) / sigma) ** 2)[:, None, :].astype(np.float32)


def test_peak_depth_recovers_sub_step_depths_and_marks_the_ends():
    depths = np.arange(-10.0, 10.01, 2.0)
    true = np.linspace(-7.9, 7.9, 200)
    r = 0.4 * _profiles(true, depths, 8.0)
    dm = peak_depth(r, depths, on_plane=0.4)
    # a parabola through three samples of a Gaussian 4 steps wide: within a tenth of a step
    # (measured 0.033 mm, no draw: 6x); confidence measured >= 0.629 (limit 0.4, 1.57x; was 0.5,
    # 1.26x), peak response within 0.042 of 1 (limit 0.07, 1.7x)
    assert np.max(np.abs(dm.depth_mm[0] - true)) < 0.1 * 2.0
    assert np.all(dm.confidence > 0.4) and np.allclose(dm.peak_response, 1.0, atol=0.07)
    # surfaces beyond the sweep peak at an end sample: no depth, no confidence (exactly 0 by
    # construction: peak_depth writes 0 where the peak is not interior)
    outside = 0.4 * _profiles(np.array([-14.0, 13.0]), depths, 8.0)
    dm = peak_depth(outside, depths, on_plane=0.4)
    assert np.all(np.isnan(dm.depth_mm)) and np.all(dm.confidence == 0)
    # nothing lit (NaN at some depth): no depth either (confidence 0 by construction: incomplete)
    r[3, 0, :5] = np.nan
    dm = peak_depth(r, depths, on_plane=0.4)
    assert np.all(np.isnan(dm.depth_mm[0, :5])) and np.all(dm.confidence[0, :5] == 0)


def test_measured_band_pools_the_aligned_profiles_to_the_true_width():
    depths = np.arange(-20.0, 20.01, 3.0)
    true = np.random.default_rng(0).uniform(-8, 8, 4000)
    r = _profiles(true, depths, 10.0)
    dm = peak_depth(r, depths)
    band = measured_band(r, depths, dm, min_confidence=0.3)
    assert band["pixels"] == 4000
    # measured 10.256-10.283 mm over seeds 0-5 (2.8 % off): 5 % is 1.8x
    assert band["fwhm_mm"] == pytest.approx(10.0, rel=0.05)


def test_peak_depth_refuses_uneven_or_too_few_depths():
    with pytest.raises(SacError, match="evenly spaced"):
        peak_depth(np.zeros((3, 2, 2)), np.array([0.0, 1.0, 3.0]))
    with pytest.raises(SacError, match="K >= 3"):
        peak_depth(np.zeros((2, 2, 2)), np.array([0.0, 1.0]))

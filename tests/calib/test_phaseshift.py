"""N-step phase shifting: sub-pixel projector coordinates (bench/bench_phaseshift.py)."""

import numpy as np
import pytest

from engine.calib.phaseshift import decode_phase_shift, phase_shift_patterns, unwrap_with_coarse
from engine.errors import SacError


def test_patterns_decode_to_their_own_columns():
    pats = phase_shift_patterns((8, 64), period_px=16, steps=4)
    phase, modulation = decode_phase_shift(pats)
    x = unwrap_with_coarse(phase, np.broadcast_to(np.arange(64), (8, 64)), period_px=16)
    np.testing.assert_allclose(x, np.broadcast_to(np.arange(64.0), (8, 64)), atol=0.02)
    assert modulation.min() > 0.95
    rows = phase_shift_patterns((40, 8), period_px=10, steps=3, axis="rows")
    assert np.all(rows[:, :, 0] == rows[:, :, 7])


@pytest.mark.parametrize("steps", [3, 8])
def test_sub_pixel_accuracy_on_a_noisy_warp(steps, bench_module):
    rms, p99 = bench_module("bench_phaseshift").synthetic(steps, shape=(200, 300))
    # ten times finer than the Gray codes' own quantisation (rms 0.29 px)
    assert rms < 0.035 and p99 < 0.1


def test_real_three_phase_captures_decode_smoothly(shared_data, bench_module):
    bench = bench_module("bench_phaseshift")
    bench.DATA = shared_data / "structured-light-kylemcdonald" / "threephase_zhang"
    fraction, noise = bench.real()
    assert fraction > 0.5 and noise < 0.06  # measured 67.8 %, 0.035 rad


def test_too_few_steps_is_one_clear_error():
    with pytest.raises(SacError, match="at least 3 steps"):
        decode_phase_shift(np.zeros((2, 4, 4), np.uint8))
    with pytest.raises(SacError, match="at least 3 steps"):
        phase_shift_patterns((4, 4), period_px=8, steps=2)
    with pytest.raises(SacError, match="steps, rows, cols"):
        decode_phase_shift(np.zeros((4, 4), np.uint8))
    with pytest.raises(SacError, match="non-finite"):
        decode_phase_shift(np.full((3, 2, 2), np.nan))

"""N-step phase shifting: sub-pixel projector coordinates (bench/bench_phaseshift.py)."""

import numpy as np
import pytest

from engine.calib.phaseshift import decode_phase_shift, phase_shift_patterns, unwrap_with_coarse
from engine.errors import SacError


def test_patterns_decode_to_their_own_columns():
    pats = phase_shift_patterns((8, 64), period_px=16, steps=4)
    phase, modulation = decode_phase_shift(pats)
    x = unwrap_with_coarse(phase, np.broadcast_to(np.arange(64), (8, 64)), period_px=16)
    # noise-free fringes: measured within 0.010 px (0.02 is 2x), modulation >= 0.997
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


def test_phase_shift_calibration_beats_gray_codes_at_depth(bench_module):
    """The calibration's homographies camera -> projector 0 of the far corner cameras of the
    simulated demo bench (its camera at 0.75 of the pixels, for time), screen at 80 mm,
    against the simulator's truth: the Gray-code centroids carry a scale bias there (the
    finest stripes seen obliquely and defocused), the fringes with the coarse Gray bits do
    not. Measured here: rms 0.210 -> 0.062 projector px, largest 0.75 -> 0.26; on the demo
    bench itself over all 16 cameras 0.134 -> 0.028 and 0.84 -> 0.19
    (bench/bench_phase_calibration.py)."""
    bench = bench_module("bench_phase_calibration")
    res = bench.homography_errors(bench.rig_variant("demo", camera_scale=0.75), 80.0, [4],
                                  cameras=(3, 12, 15))
    gray, phase = res["gray"], res[4]
    # measured ratios 0.297 (rms) and 0.344 (largest): 0.5 and 0.55 are 1.68x / 1.6x (were 0.4
    # and 0.5: 1.34x / 1.45x)
    assert phase[0] < 0.5 * gray[0], res
    assert phase[1] < 0.55 * gray[1], res


def test_calibration_with_too_few_phase_steps_is_one_line(tmp_path):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "engine.cli.main", "calibrate", "--phase-steps", "2",
                           "--out", str(tmp_path / "c.json")], capture_output=True, text=True)
    assert done.returncode == 2
    assert "at least 3 steps" in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "c.json").exists()

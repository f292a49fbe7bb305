"""Timing figures as PsychoPy reports them: intervals, late frames, latency."""

import numpy as np
import pytest

from engine.acquisition.timing import describe, interval_summary, journal_timing


def test_a_missed_refresh_is_one_late_frame_on_a_refresh_locked_display():
    period = 1 / 60
    presented = np.cumsum([0] + [period] * 10 + [2 * period] + [period] * 5)
    s = interval_summary(presented)
    assert s["refresh_locked"] and s["late"] == 1
    assert s["median_interval_s"] == pytest.approx(period) and s["max_interval_s"] == pytest.approx(2 * period)


def test_a_projector_that_presents_at_once_counts_nothing_late():
    s = interval_summary(np.cumsum([0, 1e-5, 3e-5, 1e-5, 2e-4]))
    assert not s["refresh_locked"] and s["late"] == 0


def test_journal_timing_gives_latency_and_retaken_steps():
    entries = [{"timestamp_s": 10.05 + k, "attempts": 1 + (k == 2), "meta": {"presented_s": 10.0 + k}}
               for k in range(5)]
    s = journal_timing(entries)
    assert s["median_latency_s"] == pytest.approx(0.05) and s["retaken"] == 1
    assert "latency presented->captured 50.0 ms median" in describe(s)

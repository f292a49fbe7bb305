"""A tilted focal plane: a screen tilted in the simulator is on-plane over its whole area when
the patterns and rectification are focused with its tilt, and off-plane with no tilt."""

import importlib.util
from pathlib import Path

import numpy as np


def _bench():
    path = Path(__file__).resolve().parents[2] / "bench" / "bench_tilt.py"
    spec = importlib.util.spec_from_file_location("bench_tilt", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_tilted_screen_is_on_plane_at_the_right_tilt_only():
    bench = _bench()
    base, base_mask = bench.response(0.0, 0.0, trials=12)
    on_plane = float(np.median(base[base_mask]))
    right, mask = bench.response(25.0, 25.0, trials=12)
    wrong, wrong_mask = bench.response(25.0, 0.0, trials=12)
    rel_right, rel_wrong = right[mask] / on_plane, wrong[wrong_mask] / on_plane
    assert np.median(rel_right) >= 0.9
    # over the whole area about as often on-plane as the untilted screen is
    own = np.mean(base[base_mask] / on_plane >= 0.9)
    assert np.mean(rel_right >= 0.9) >= 0.9 * own
    # the same screen focused flat: its rows away from the middle are off the plane
    assert np.median(rel_wrong) < 0.5
    assert np.mean(rel_wrong >= 0.9) < 0.3


def test_sweep_and_acquire_refuse_a_tilt_the_rig_cannot_focus(tmp_path):
    import subprocess
    import sys
    for command in (["sweep", "--depths=-10:10:10"], ["acquire", "--trials", "4"]):
        out = tmp_path / command[0]
        done = subprocess.run([sys.executable, "-m", "engine.cli.main", *command, "--tilt", "79,0",
                               "--out", str(out)], capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        assert "tilt" in done.stderr and "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert not out.exists() or not any(out.iterdir())

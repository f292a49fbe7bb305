"""A tilted focal plane: a screen tilted in the simulator is on-plane over its whole area when
the patterns and rectification are focused with its tilt, and off-plane with no tilt."""

import numpy as np


def test_tilted_screen_is_on_plane_at_the_right_tilt_only(bench_module):
    bench = bench_module("bench_tilt")
    base, base_mask = bench.response(0.0, 0.0, trials=12)
    on_plane = float(np.median(base[base_mask]))
    right, mask = bench.response(25.0, 25.0, trials=12)
    wrong, wrong_mask = bench.response(25.0, 0.0, trials=12)
    rel_right, rel_wrong = right[mask] / on_plane, wrong[wrong_mask] / on_plane
    # measured (scripts/threshold-figures): median 0.993 (1 - it: 15x inside), sharp share 0.717
    # of the own 0.733 (0.978 against 0.9: 4.5x on the shortfall); the wrong plane 0.166 (3x) and
    # 0.097 (3.1x)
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


def test_curved_rig_cross_section_off_the_reference_plane_is_sharper_with_exact_refocus(bench_module):
    """relief moved 40 mm towards the curved rig and focused there: the exact homographies give
    the predicted band (within 25%), translation-only a wider, lower one."""
    bench = bench_module("bench_curved")
    from engine.devices.simulated import SimulatedBench
    from engine.sim.load import make_renderer
    from engine.sim.scene import load_scene_document
    from engine.sim.truth import ground_truth

    scene = load_scene_document("relief")
    for obj in scene["objects"]:
        obj["center_mm"] = [*obj["center_mm"][:2], obj["center_mm"][2] + 40.0]
    simulated = SimulatedBench(renderer=make_renderer("curved", scene, seed=0))
    exact = simulated.calibration_truth()
    truth = ground_truth(simulated.renderer, camera=exact.central_camera(), focal_depth_mm=40.0)
    good = bench.band(simulated, exact, truth, 40.0, prediction_calibration=exact, trials=24)
    flat = bench.band(simulated, bench.flattened(exact), truth, 40.0, prediction_calibration=exact, trials=24)
    assert abs(good["fwhm_ratio"] - 1.0) <= 0.25
    assert good["measured_fwhm_mm"] < flat["measured_fwhm_mm"]
    assert good["peak"] > flat["peak"]

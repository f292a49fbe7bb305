"""Advice that is true (issue 21, 11; issue 23, 4): a run stopped before its first frame
removes the session it made and says so, instead of "continue with: sac acquire --resume"
for a folder that is gone; a camera that cannot see the frame-id card is told about
--verify."""

import os

from engine.cli.main import main


def test_a_capture_failure_at_step_0_removes_the_session_and_says_so(tmp_path, capsys,
                                                                      demo_calibration_file):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "s"
    code = main(["acquire", "--projector", "null", "--camera", f"folder:{tmp_path / 'empty'}",
                 "--calib", str(demo_calibration_file), "--timeout-s", "0.2", "--retries", "0",
                 "--trials", "2", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "step 0" in err and "nothing was written (no folder is left)" in err
    assert "--resume" not in err and sorted(os.listdir(tmp_path)) == ["empty"]


def test_an_unreadable_frame_id_mentions_verify(demo_calibration_file):
    """A camera that does not look at the projector (pylon's emulator) sees a dark frame-id
    patch: the refusal names the way out, --verify brightness."""
    import numpy as np

    from engine.acquisition.verify import make_check
    from engine.base.plan import Step
    from engine.calib.io import load_calibration

    calibration = load_calibration(demo_calibration_file, rig_name="demo")
    check = make_check(calibration, "frame-id")
    dark = np.zeros(calibration.camera_format.array_shape, calibration.camera_format.dtype)
    verdict = check.check(Step(1, "trial", 0, 5), dark)
    assert not verdict.ok and "--verify brightness" in verdict.reason

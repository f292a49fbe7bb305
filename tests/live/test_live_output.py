"""``sac live``'s output folder (issue 21, 4, 8 and 11; issue 23, 9): every late check made
before the first trial, nothing left behind by a refusal, a video readable after every frame,
frame names matching ``live.json``, and ``--resume`` finishing a stopped run."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from engine.errors import SacError
from engine.live.record import LiveRecord, frame_name
from engine.live.video import MjpegAvi, count_readable_frames

SMALL = ["live", "--scene", "soldier", "--trials", "4", "--window", "4", "--every", "2", "--quiet"]


def sac(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("extra,says", [
    (["--aim", "5@100", "--frames", "10"], "trial 100 is never reached"),
    (["--save-ring", "ring", "--frames", "6"], "give --ring"),
    (["--frames", "2"], "less than --window"),
    (["--aim", "5000@2", "--frames", "6"], "5000"),   # failed at trial 2 (a plane the rig cannot see)
    # issue 21's "Unable to allocate 5.06 GiB": refused at once (no frame could come), and
    # with enough frames on the memory plan (42 GiB for the demo rig)
    (["--frames", "8", "--window", "4096", "--trials", "4096", "--dlp", "dlpc900"], "less than --window"),
    (["--frames", "5000", "--window", "4096", "--trials", "4096", "--dlp", "dlpc900"], "of memory"),
    (["--frames", "8", "--ring", "100000"], "of memory"),   # grew 2.6 MB a trial, unchecked
])
def test_late_checks_come_first_and_leave_nothing(tmp_path, extra, says):
    result = sac(*SMALL, *extra, "--out", "out", cwd=tmp_path)
    assert result.returncode == 2 and says in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert "continue with" not in result.stderr
    assert os.listdir(tmp_path) == []


def test_save_ring_into_a_non_empty_folder_is_refused_first(tmp_path):
    (tmp_path / "ring").mkdir()
    (tmp_path / "ring" / "mine.txt").write_text("keep")
    result = sac(*SMALL, "--ring", "2", "--save-ring", "ring", "--frames", "6", "--out", "out",
                 cwd=tmp_path)
    assert result.returncode == 2 and "not empty" in result.stderr
    assert sorted(os.listdir(tmp_path)) == ["ring"] and os.listdir(tmp_path / "ring") == ["mine.txt"]


def test_an_empty_folder_camera_is_one_line_and_removes_the_folder(tmp_path, demo_calibration_file):
    """CaptureTimeout was a traceback and left out/ behind."""
    (tmp_path / "empty").mkdir()
    result = sac("live", "--projector", "null", "--camera", f"folder:{tmp_path / 'empty'}",
                 "--calib", demo_calibration_file, "--trials", "4", "--window", "4", "--frames", "6",
                 "--quiet", "--out", tmp_path / "out")
    assert result.returncode == 2 and "no new file" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "no video frame was written (no folder is left)" in result.stderr
    assert sorted(os.listdir(tmp_path)) == ["empty"]


def test_the_video_is_readable_after_every_frame(tmp_path):
    """OpenCV's VideoWriter left 0 readable frames when killed; here the file on disk, copied
    after each frame (what a kill leaves), holds every frame appended so far."""
    video = MjpegAvi(tmp_path / "v.avi", shape_rc=(24, 32), fps=10)
    for k in range(5):
        video.append(np.full((24, 32), 40 * k, np.uint8))
        (tmp_path / f"copy{k}.avi").write_bytes((tmp_path / "v.avi").read_bytes() + b"00dc\xff")
        assert count_readable_frames(tmp_path / f"copy{k}.avi") == k + 1
    video.close()
    assert count_readable_frames(tmp_path / "v.avi") == 5


def test_a_stopped_run_resumes_to_the_same_frames(tmp_path):
    """A run stopped after its second video frame (its live.json says so, a third PNG was
    already written) is finished by --resume: the frames, names and video of a whole run."""
    whole = sac(*SMALL, "--frames", "10", "--out", tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    report = json.loads((tmp_path / "whole" / "live.json").read_text())
    trials = [e["trial"] for e in report["images"]]
    assert trials == [3, 5, 7, 9]   # the window's last trial names the frame (was trial + 1)
    assert [e["file"] for e in report["images"]] == [frame_name(t) for t in trials]
    assert sorted(os.listdir(tmp_path / "whole" / "video")) == [f"frame_{t:06d}.png" for t in trials]
    assert report["state"] == "done" and report["video_fps"] == 10.0

    stopped = tmp_path / "stopped"
    import shutil

    shutil.copytree(tmp_path / "whole", stopped)
    report.update(state="running", images=report["images"][:2])
    (stopped / "live.json").write_text(json.dumps(report))
    (stopped / "made-by.json").unlink()
    resumed = sac("live", "--resume", "--quiet", "--out", stopped)
    assert resumed.returncode == 0, resumed.stderr
    again = json.loads((stopped / "live.json").read_text())
    assert [e["trial"] for e in again["images"]] == trials and again["state"] == "done"
    assert sorted(os.listdir(stopped / "video")) == sorted(os.listdir(tmp_path / "whole" / "video"))
    assert count_readable_frames(stopped / "video.avi") == len(trials)
    assert not [p for p in stopped.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]
    done = sac("live", "--resume", "--quiet", "--out", stopped)
    assert done.returncode == 2 and "is complete" in done.stderr


def test_a_damaged_report_is_refused_in_one_line(tmp_path):
    folder = tmp_path / "out"
    record = LiveRecord.create(folder, argv=["--out", str(folder)], fps=10)
    record.add_frame(np.zeros((8, 8), np.uint8), {"trial": 3, "depth_mm": 0.0,
                                                   "file": frame_name(3)}, white=1.0)
    record.stop()
    record.close()
    doc = json.loads((folder / "live.json").read_text())
    for damage in ({"images": [{"trial": 3, "depth_mm": 0.0, "file": "/etc/passwd"}]},
                   {"images": "x"}, {"state": "odd"}, {"argv": "live"}, {"video_fps": 0}):
        (folder / "live.json").write_text(json.dumps({**doc, **damage}))
        with pytest.raises(SacError) as info:
            LiveRecord.resume(folder)
        assert "\n" not in str(info.value) and "live report" in str(info.value)
        assert not (folder / ".sac-lock").exists()

"""``sac live`` on the simulated bench: video frames, the report, the ring saved on request,
bad input as one line."""

import json
import subprocess
import sys


def sac(*args):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *args], capture_output=True,
                          text=True)


def test_sac_live_writes_video_report_and_ring(tmp_path):
    out, ring = tmp_path / "live", tmp_path / "ring"
    result = sac("live", "--scene", "soldier", "--trials", "4", "--window", "4", "--frames", "7",
                 "--every", "2", "--ring", "3", "--save-ring", str(ring), "--dlp", "dlpc350",
                 "--aim", "6@5", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "live.json").read_text())
    assert report["trials"] == 7 and report["window"] == 4
    # window full after trial 3 (frame made), then trial 5: re-aimed at trial 5, so no frame
    # until the new window is full again
    assert [i["trial"] for i in report["images"]] == [3]
    assert report["images"][0]["ncc_with_target_now"] > 0.3
    assert (out / report["images"][0]["file"]).is_file() and (out / "video.avi").is_file()
    saved = json.loads((ring / "live.json").read_text())
    assert [f["trial"] for f in saved["frames"]] == [4, 5, 6]
    assert [f["bitplane"] for f in saved["frames"]] == ["G4", "G5", "G6"]
    assert [f["depth_mm"] for f in saved["frames"]] == [0.0, 6.0, 6.0]
    assert all((ring / f["file"]).is_file() for f in saved["frames"])


def test_sac_live_shows_the_reference_cameras_confocal_image_on_request(tmp_path):
    out = tmp_path / "one"
    result = sac("live", "--scene", "soldier", "--trials", "4", "--window", "4", "--frames", "4",
                 "--show", "confocal", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "live.json").read_text())
    assert report["images"][0]["ncc_with_target_now"] > 0.3


def test_sac_live_refuses_an_unbalanced_window_in_one_line(tmp_path):
    result = sac("live", "--trials", "16", "--window", "20", "--frames", "4", "--out", str(tmp_path / "x"))
    assert result.returncode == 2
    assert "not a multiple" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    bad = sac("live", "--aim", "twelve", "--out", str(tmp_path / "y"))
    assert bad.returncode == 2 and "--aim" in bad.stderr and "Traceback" not in bad.stderr

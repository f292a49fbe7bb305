"""``sac sweep`` as a command: kill -9 mid-sweep then --resume gives the uninterrupted result,
and bad input is one line on stderr with exit code 2, with nothing written."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from engine.cli.main import main
from engine.sessions.reader import read_session
from engine.sweep.stack import read_stack

SCENE = {"schema": "sac-scene", "schema_version": 1, "name": "tilted",
         "description": "a tilted plane", "target": "slab",
         "objects": [{"type": "plane", "name": "slab", "center_mm": [0, 0, 0],
                      "size_mm": [200, 200], "tilt_deg": [30, 0],
                      "texture": {"kind": "constant", "albedo": 0.8}}]}
SMALL = ["--rig", "demo", "--pattern", "pseudo-random", "--trials", "4", "--tile-px", "16",
         "--margin-px", "2", "--seed", "4", "--depths=-6:6:3", "--quiet"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "tilted.json"
    path.write_text(json.dumps(SCENE))
    return str(path)


@pytest.fixture(scope="module")
def straight(tmp_path_factory, scene):
    out = tmp_path_factory.mktemp("straight") / "sweep"
    assert main(["sweep", *SMALL, "--scene", scene, "--out", str(out)]) == 0
    return out


def test_kill_9_mid_sweep_then_resume_equals_an_uninterrupted_sweep(tmp_path, scene, straight):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "engine.cli.main", "sweep", *SMALL,
                             "--scene", scene, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "depth_002_+000.000mm" / "journal.jsonl"  # third of five depths
    deadline = time.monotonic() + 120
    while not journal.exists() or journal.read_bytes().count(b"\n") < 2:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.003)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # not a threshold: a journal line per step (4 trials + the floodlit one), so < 5 lines means
    # killed inside the depth by construction of this check
    assert journal.read_bytes().count(b"\n") < 5, "the kill must land inside the third depth"
    assert not (out / "stack.tif").exists()
    assert json.loads((out / "sweep.json").read_text())["state"] == "acquiring"

    assert main(["sweep", "--resume", "--quiet", "--out", str(out)]) == 0
    report = json.loads((out / "sweep.json").read_text())
    assert report["state"] == "done"
    assert report["sessions"] == json.loads((straight / "sweep.json").read_text())["sessions"]
    for name in report["sessions"]:
        for (sa, a), (sb, b) in zip(read_session(out / name), read_session(straight / name),
                                    strict=True):
            assert sa == sb and np.array_equal(a, b), f"{name} step {sa.index} differs"
    for name in ("stack.tif", "stack-sap.tif"):
        # the frames are equal byte for byte (above): the stacks agree to float32 rounding
        np.testing.assert_allclose(read_stack(out / name), read_stack(straight / name),
                                   rtol=1e-6, atol=1e-9, equal_nan=True)
    # resuming a finished sweep acquires nothing and writes the same outputs
    before = {p.name: p.stat().st_mtime_ns for p in (out / report["sessions"][0] / "frames").iterdir()}
    assert main(["sweep", "--resume", "--quiet", "--out", str(out)]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (out / report["sessions"][0] / "frames").iterdir()}
    assert before == after


@pytest.mark.parametrize("depths,message", [
    ("1:2", "must be A:B:STEP"),
    ("a:b:c", "must be three numbers"),
    ("0:10:0", "step must be positive"),
    ("0:10:-2", "step must be positive"),
    ("5:0:1", "needs A < B"),
    ("0:1:1", "at least 3"),
    ("1190:1210:10", "focal distance"),
    ("1150:1200:10", "focal distance"),
    ("0:nan:1", "finite"),
])
def test_bad_depths_are_one_line_and_exit_code_2(tmp_path, capsys, depths, message):
    out = tmp_path / "never"
    assert main(["sweep", "--scene", "screen", f"--depths={depths}", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sac: error:") and message in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("argv,message", [
    (["sweep", "--out", "{tmp}/s"], "--depths A:B:STEP is required"),
    (["sweep", "--depths=0:4:2", "--depth-mm", "3", "--out", "{tmp}/s"], "not --depth-mm"),
    (["sweep", "--depths=0:4:2", "--no-floodlit", "--out", "{tmp}/s"], "needs the floodlit"),
    (["sweep", "--depths=0:4:2", "--pattern", "wobbly", "--out", "{tmp}/s"], "unknown pattern"),
    (["sweep", "--depths=0:4:2", "--trials", "0", "--out", "{tmp}/s"], "trials"),
    (["sweep", "--depths=0:4:2", "--out", "{straight}"], "already exists"),
    (["sweep", "--resume", "--out", "{tmp}"], "not a sweep folder"),
    (["sweep", "--depths=0:4:2", "--min-confidence", "1.5", "--out", "{tmp}/s"], "--min-confidence"),
])
def test_cli_errors_are_one_line_with_exit_code_2(tmp_path, straight, capsys, argv, message):
    argv = [a.format(tmp=tmp_path, straight=straight) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sac: error:") and message in err[0], err
    assert not (tmp_path / "s").exists()


def test_the_installed_command_exits_2_without_a_traceback(tmp_path):
    done = subprocess.run([sys.executable, "-m", "engine.cli.main", "sweep", "--depths=0:10:0",
                           "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "Traceback" not in done.stderr


def test_the_planned_bytes_bound_what_the_sweep_wrote(straight):
    """``sweep_bytes`` counts the frames exactly (the session writer's uncompressed TIFFs) and
    bounds the outputs (the OME-Zarr store at its uncompressed size): it may overshoot by the
    compression of the store and the manifest allowance: 0.4% on the README sweep (895.6 MB
    planned, 891.6 MB written) and 1.6% here; 10% leaves a margin over both."""
    from engine.calib.structure import Calibration
    from engine.sweep.sizes import folder_bytes, sweep_bytes
    from engine.storage.json_reader import read_json

    sessions = json.loads((straight / "sweep.json").read_text())["sessions"]
    manifest = read_json(straight / sessions[0] / "manifest.json", what="manifest")
    calibration = Calibration.from_dict(manifest["calibration"])
    steps = len(list((straight / sessions[0] / "frames").iterdir()))
    planned = sweep_bytes(calibration, depths=len(sessions), steps_per_depth=steps)
    frames = sum(p.stat().st_size for s in sessions for p in (straight / s / "frames").iterdir())
    assert planned["frames"] == frames
    written = folder_bytes(straight)
    # measured overshoot 1.6 % here, 0.4 % on the README sweep: 10 % is 6x
    assert written <= planned["total"] <= 1.10 * written, (written, planned)


def test_a_sweep_the_disk_cannot_hold_is_refused_before_anything_is_written(
        tmp_path, scene, capsys, monkeypatch):
    import collections
    import shutil

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 20 * 2**20, 20 * 2**20))
    out = tmp_path / "s"
    assert main(["sweep", *[a for a in SMALL if a != "--quiet"], "--scene", scene,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("sac: error: the sweep (5 depths x 5 frames) needs about"), err
    assert "has only 20.0 MiB free" in err[0] and len(err) == 1
    assert not out.exists()

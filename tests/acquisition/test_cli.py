"""``sac acquire`` / ``sac plan`` on the simulated bench: the session reconstructs to the same
confocal sums as the in-memory path, survives kill -9 + --resume, and a plan folder filled by
"other software" reads back as the same frames."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from engine.cli.main import main
from engine.devices.simulated import SimulatedBench
from engine.pipeline.listener import ConfocalListener
from engine.sessions.reader import open_session, iter_frames, read_session

RIG, SCENE, SEED, TRIALS = "demo", "screen", 3, 12
PLAN_ARGS = ["--rig", RIG, "--pattern", "sinuous", "--tile-px", "16", "--margin-px", "2",
             "--depth-mm", "0", "--seed", str(SEED)]
ARGS = [*PLAN_ARGS, "--scene", SCENE, "--quiet"]


def reconstruct(folder) -> dict:
    """The confocal accumulator of a session, fed step by step as ``sac reconstruct`` would."""
    from engine.patterns.sequence import from_params

    session = open_session(folder)
    listener = ConfocalListener(session.calibration, from_params(session.plan.pattern),
                                focal_plane=session.plan.focal_plane)
    try:
        for step, frame in iter_frames(session):
            listener.on_frame(step, frame)
        return {k: np.array(v) for k, v in listener.accumulator.arrays.items()}
    finally:
        listener.close()


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "session"
    assert main(["acquire", *ARGS, "--trials", str(TRIALS), "--out", str(out)]) == 0
    return out


def assert_same_reconstruction(a: dict, b: dict) -> None:
    """Every accumulator array equal; S0 to float32 rounding, because the accumulator's S0 is
    not bitwise reproducible even between two identical in-memory runs (seen: 3e-11 of 0.9)."""
    assert a.keys() == b.keys()
    for key in a:
        if key == "S0":
            # float32 rounding (the docstring's reason); exact otherwise, by construction
            np.testing.assert_allclose(a[key], b[key], rtol=1e-6, atol=1e-9)
        else:
            assert np.array_equal(a[key], b[key]), key


def test_acquired_session_reconstructs_like_the_in_memory_path(session):
    from engine.demo.acquire import confocal_run
    from engine.pipeline.frames import PlanFrames
    from engine.pipeline.run import run_in_memory

    bench = SimulatedBench(RIG, SCENE, seed=SEED)
    listener = confocal_run(bench, bench.calibration_truth(), family="sinuous", trials=TRIALS,
                            tile_px=16, margin_px=2, seed=SEED)
    try:
        memory = {k: np.array(v) for k, v in listener.accumulator.arrays.items()}
        # the camera frames of the in-memory loop, for a bit-exact comparison
        captured = []
        run_in_memory(bench.projector, bench.camera, open_session(session).plan,
                      PlanFrames(listener.calibration, listener.patterns), _Null(),
                      on_step=lambda step, c: captured.append(c.image.copy()))
    finally:
        listener.close()
    disk = reconstruct(session)
    assert memory["n1"].sum() > 0 and memory["F_sum"].max() > 0
    assert_same_reconstruction(memory, disk)
    frames = [f for _, f in read_session(session)]
    assert len(frames) == len(captured) == TRIALS + 1
    assert all(np.array_equal(a, b) for a, b in zip(frames, captured))
    manifest = open_session(session).manifest
    assert manifest["acquisition"]["devices"]["bench"]["simulation"]["scene"] == SCENE
    assert manifest["plan"]["pattern"]["family"] == "sinuous"


class _Null:
    def on_frame(self, step, frames):
        pass


def test_the_simulated_camera_sees_the_frame_id_of_every_step(session):
    import json

    entries = [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()]
    assert [e["seen_id"] for e in entries] == [e["frame_id"] for e in entries]
    assert [e["frame_id"] for e in entries] == list(range(TRIALS + 1))


def test_kill_9_during_sac_acquire_then_resume(tmp_path, session):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "engine.cli.main", "acquire", *ARGS,
           "--trials", str(TRIALS), "--out", str(out)]
    kill_at = random.Random(11).randint(2, TRIALS - 3)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    journal = out / "journal.jsonl"
    while not journal.exists() or journal.read_bytes().count(b"\n") < kill_at:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert journal.read_bytes().count(b"\n") < TRIALS + 1, "the kill must land mid-run"
    done = subprocess.run([sys.executable, "-m", "engine.cli.main", "acquire", "--resume",
                           "--quiet", "--out", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"wrote {TRIALS + 1} steps" in done.stderr

    straight = session  # the same command, uninterrupted
    for (sa, a), (sb, b) in zip(read_session(out), read_session(straight), strict=True):
        assert sa == sb and np.array_equal(a, b), f"step {sa.index} differs"
    assert_same_reconstruction(reconstruct(out), reconstruct(straight))


def test_plan_folder_filled_by_other_software_reads_as_the_same_frames(tmp_path, session):
    plan_dir = tmp_path / "plan"
    assert main(["plan", *PLAN_ARGS, "--trials", str(TRIALS), "--out", str(plan_dir)]) == 0
    from engine.sessions.manifest import manifest_plan, read_manifest

    steps = list(manifest_plan(read_manifest(plan_dir)).steps())
    bench = SimulatedBench(RIG, SCENE, seed=SEED)
    bench.camera.open()
    for step in steps:  # "other software": show each PNG, save each capture as a TIFF
        frame = cv2.imread(str(plan_dir / "projector" / f"{step.name}.png"), cv2.IMREAD_UNCHANGED)
        bench.projector.show(frame[None], frame_id=step.frame_id)
        assert cv2.imwrite(str(plan_dir / "frames" / f"{step.name}.tiff"),
                           bench.camera.capture().image[0])
    for (sa, a), (sb, b) in zip(read_session(plan_dir), read_session(session), strict=True):
        assert sa == sb and np.array_equal(a, b), f"step {sa.index} differs"


@pytest.mark.parametrize("argv,message", [
    (["acquire", "--resume", "--out", "/nonexistent/session"], "does not exist"),
    (["acquire", "--projector", "null", "--camera", "folder:/tmp", "--out", "/tmp/x"],
     "real devices need --calib"),
    (["acquire", "--pattern", "wobbly", "--scene", SCENE, "--out", "{tmp}/s"],
     "unknown pattern family"),
    (["plan", "--trials", "2", "--out", "{session}"], "already exists"),
])
def test_cli_errors_are_one_line_with_exit_code_2(tmp_path, session, capsys, argv, message):
    argv = [a.format(tmp=tmp_path, session=session) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("sac: error:")


def test_reconstruction_is_deterministic(session):
    """The same frames give the same bytes (issue 13: 1-2 pixels differed by ~1e-8 in 1 of
    3 repeats while two rectification threads shared OpenCV's pool)."""
    first = reconstruct(session)
    for _ in range(2):
        again = reconstruct(session)
        assert all(np.array_equal(first[key], again[key]) for key in first)


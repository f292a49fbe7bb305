"""kill -9 of a process running an acquisition at a random step, then resume: the session
completes and holds exactly the frames of an uninterrupted run with the same seed."""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from engine.base.plan import Plan
from engine.sessions.reader import read_session

from .fakes import make_calibration, truth_frames
from .test_sequencer import SEED, run_sync

TESTS_DIR = Path(__file__).resolve().parent.parent
TRIALS = 40

SCRIPT = r"""
import sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from acquisition.fakes import make_calibration
from acquisition.test_sequencer import run_sync
from engine.base.plan import Plan
folder, trials, resume = Path(sys.argv[2]), int(sys.argv[3]), sys.argv[4] == "resume"
outcome, _, _ = run_sync(folder, Plan(trials, {"kind": "test"}), make_calibration(),
                         resume=resume, period_s=0.01)
print(outcome.state, outcome.written)
"""


def journal_lines(folder: Path) -> int:
    try:
        return (folder / "journal.jsonl").read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def acquire_in_subprocess(folder: Path, *, resume: bool):
    return subprocess.Popen([sys.executable, "-c", SCRIPT, str(TESTS_DIR), str(folder),
                             str(TRIALS), "resume" if resume else "new"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("seed", [1, 2])
def test_kill_9_then_resume_equals_an_uninterrupted_run(tmp_path, seed):
    kill_at = random.Random(seed).randint(3, TRIALS - 3)
    folder = tmp_path / "killed"
    proc = acquire_in_subprocess(folder, resume=False)
    deadline = time.monotonic() + 60
    while journal_lines(folder) < kill_at:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "the acquisition did not progress"
        time.sleep(0.002)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    written = journal_lines(folder)
    assert kill_at <= written < TRIALS + 1, "the kill must land mid-acquisition"

    proc = acquire_in_subprocess(folder, resume=True)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.split() == ["done", str(TRIALS + 1)]
    assert not list((folder / "frames").glob("*.tmp"))

    plan, calibration = Plan(TRIALS, {"kind": "test"}), make_calibration()
    run_sync(tmp_path / "straight", plan, calibration)
    killed = list(read_session(folder))
    straight = list(read_session(tmp_path / "straight"))
    truth = truth_frames(plan, calibration, seed=SEED)
    assert len(killed) == len(straight) == TRIALS + 1
    for (step_a, a), (step_b, b), t in zip(killed, straight, truth):
        assert step_a == step_b
        assert np.array_equal(a, b) and np.array_equal(a, t), f"step {step_a.index} differs"

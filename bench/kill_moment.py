"""What the kill benchmarks share (``bench/kill_acquire.py``, ``bench/kill_live.py``): ``sac``
run as a child process, a signal sent to it at a chosen moment, and what a killed run left."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
LOCK_NAME = ".sac-lock"


def sac(*args) -> subprocess.Popen:
    """``python -m engine.cli.main ARGS`` on this checkout, its output captured as text."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "engine.cli.main", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def signal_when(proc: subprocess.Popen, ready: Callable[[], bool] | None, *,
                sig: int = signal.SIGKILL, wait_s: float = 0.0,
                poll_s: float = 0.01) -> tuple[float, str]:
    """Send ``sig`` to ``proc`` once ``ready()`` holds (polled every ``poll_s``) or it has
    ended; with ``ready`` None, after ``wait_s`` seconds. Waits for it to end; returns the
    seconds from the call to its end and what it wrote on stderr."""
    start = time.monotonic()
    if ready is None:
        time.sleep(wait_s)
    else:
        while proc.poll() is None and not ready():
            time.sleep(poll_s)
    proc.send_signal(sig)
    _, err = proc.communicate()
    return time.monotonic() - start, err


def leftovers(folder: Path, suffixes: tuple[str, ...]) -> list[str]:
    """Names under ``folder`` a clean run never leaves: temporary files (``suffixes``) and
    lock files."""
    return sorted(p.name for p in folder.rglob("*")
                  if p.name.endswith(suffixes) or p.name == LOCK_NAME)

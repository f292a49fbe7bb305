"""Timing shared by the bench scripts: candidates measured in turns, best of the rounds.

Scripts import it as a sibling (``python bench/bench_x.py`` puts ``bench/`` on the path).
"""

from __future__ import annotations

import time

import numpy as np


def interleaved_ms(candidates: dict, rounds: int, *, number: int = 1) -> dict:
    """Best time in ms of each callable: the mean of ``number`` calls, best of ``rounds``
    rounds taken in turns so that load changes hit every candidate alike (after one warm-up
    call each: allocation, thread pools)."""
    best = {name: np.inf for name in candidates}
    for fn in candidates.values():
        fn()
    for _ in range(rounds):
        for name, fn in candidates.items():
            start = time.perf_counter()
            for _ in range(number):
                fn()
            best[name] = min(best[name], (time.perf_counter() - start) / number)
    return {name: t * 1e3 for name, t in best.items()}


def best_ms(fn, *, repeat: int = 7, number: int = 20) -> float:
    """Best of ``repeat`` mean times of ``number`` calls, in ms (robust to a busy machine)."""
    return interleaved_ms({"fn": fn}, repeat, number=number)["fn"]


def cpu_model() -> str:
    """The CPU model name (/proc/cpuinfo), printed beside every measured ratio."""
    import platform
    from pathlib import Path

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"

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


def load_average() -> str:
    """``uptime``'s load averages (1, 5 and 15 minutes), printed beside every timing: on a
    shared machine wall times say more about the others' load than about the code."""
    import os

    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def cpu_timed(fn, count: int) -> dict:
    """Run ``fn`` ``count`` times back to back: ``wall_s``, ``process_s`` (CPU of every thread
    of the process, OpenCV's pool included), ``thread_s`` (CPU of the calling thread) and
    ``gc`` (garbage collections during the run). CPU time is what a quiet machine would
    take (the load only adds waiting), so ``count / process_s`` predicts the quiet rate."""
    import gc

    collections = sum(s["collections"] for s in gc.get_stats())
    wall, process, thread = time.perf_counter(), time.process_time(), time.thread_time()
    for _ in range(count):
        fn()
    return {"wall_s": time.perf_counter() - wall, "process_s": time.process_time() - process,
            "thread_s": time.thread_time() - thread,
            "gc": sum(s["collections"] for s in gc.get_stats()) - collections}


def thread_cpu_s() -> dict[int, float]:
    """CPU seconds (user + system) used so far by each thread of this process, by native
    thread id (``/proc/self/task``; empty where there is none): to split a multi-threaded
    run's CPU between its threads (``threading.Thread.native_id``)."""
    import os
    from pathlib import Path

    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for task in Path("/proc/self/task").glob("*"):
        try:
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue   # the thread ended meanwhile
        out[int(task.name)] = (int(fields[11]) + int(fields[12])) / tick   # utime, stime
    return out

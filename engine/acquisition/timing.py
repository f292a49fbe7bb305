"""Timing figures as PsychoPy reports them: presentation intervals, late frames, latency.

A display that is refresh-locked presents frames at multiples of its refresh period; an
interval longer than 1.5 median intervals means a refresh was missed (PsychoPy's "dropped
frame"). Projectors that are not refresh-locked (the simulated and null ones) present at once:
their intervals measure the caller, so no frame is counted late. Latency is from a frame
being presented to the end of the first capture that shows it.
"""

from __future__ import annotations

import numpy as np

LATE_FACTOR = 1.5
REFRESH_LOCKED_S = 2e-3  # median intervals below this are not a display's refresh


def interval_summary(presented_s) -> dict:
    """Intervals between consecutive presentation times (s): median, max, late count."""
    t = np.asarray(list(presented_s), float)
    if t.size < 2:
        return {"frames": int(t.size), "median_interval_s": None, "max_interval_s": None,
                "late": 0, "refresh_locked": False}
    d = np.diff(t)
    median = float(np.median(d))
    locked = median >= REFRESH_LOCKED_S
    late = int(np.count_nonzero(d > LATE_FACTOR * median)) if locked else 0
    return {"frames": int(t.size), "median_interval_s": median, "max_interval_s": float(d.max()),
            "late": late, "refresh_locked": bool(locked)}


def latency_summary(latencies_s) -> dict:
    """Median and max of presented -> captured latencies (s); None when there are none."""
    x = np.asarray([v for v in latencies_s if v is not None], float)
    if x.size == 0:
        return {"median_latency_s": None, "max_latency_s": None}
    return {"median_latency_s": float(np.median(x)), "max_latency_s": float(x.max())}


def journal_timing(entries) -> dict:
    """Timing of a session from its journal entries: intervals, latency, retaken steps."""
    entries = list(entries)
    presented = [e["meta"]["presented_s"] for e in entries if "presented_s" in e.get("meta", {})]
    latencies = [e["timestamp_s"] - e["meta"]["presented_s"] for e in entries
                 if "presented_s" in e.get("meta", {})]
    return {**interval_summary(presented), **latency_summary(latencies),
            "retaken": sum(1 for e in entries if int(e.get("attempts", 1)) > 1)}


def describe(summary: dict) -> str:
    """One line for people: "presentation 16.7 ms median (2 late), latency 41 / 55 ms"."""
    ms = lambda v: "n/a" if v is None else f"{1000 * v:.1f} ms"  # noqa: E731
    parts = []
    if summary.get("median_interval_s") is not None:
        late = (f"{summary['late']} late" if summary["refresh_locked"]
                else "not refresh-locked")
        parts.append(f"presentation interval {ms(summary['median_interval_s'])} median, "
                     f"{ms(summary['max_interval_s'])} max ({late})")
    if summary.get("median_latency_s") is not None:
        parts.append(f"latency presented->captured {ms(summary['median_latency_s'])} median, "
                     f"{ms(summary['max_latency_s'])} max")
    if "retaken" in summary:
        parts.append(f"{summary['retaken']} steps retaken")
    return "; ".join(parts) or "no timing recorded"


def session_timing(folder) -> str:
    """One line on a session's presentation intervals, latency and retaken steps, from its
    journal (what ``sac acquire`` prints at the end and the lab shows after a run)."""
    import json
    from pathlib import Path

    from engine.sessions.manifest import manifest_paths, read_manifest

    _, journal = manifest_paths(Path(folder), read_manifest(Path(folder)))
    entries = [json.loads(line) for line in journal.read_text().splitlines() if line.strip()]
    return "timing: " + describe(journal_timing(entries))

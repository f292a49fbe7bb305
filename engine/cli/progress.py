"""Progress of long commands on stderr: counts, rate and ETA.

On a terminal one line is redrawn with carriage returns; otherwise (a log file, a pipe, CI)
one plain line is written per update, at most every ``min_interval_s``, so logs stay readable.
The first and the last update are always shown. ETA comes from this run's own rate, so a
resumed run does not count the steps an earlier run wrote.

    line = ProgressLine(40, label="sweep", unit="steps")
    for k in range(40):
        ...
        line.update(k + 1, note=f"depth {depth:g} mm")
    line.close()

``sequencer_progress(line)`` adapts it to the sequencer's ``on_progress`` callback.
"""

from __future__ import annotations

import sys
import time
import weakref

BAR_WIDTH = 24
_LINES: "weakref.WeakSet[ProgressLine]" = weakref.WeakSet()


def close_open_lines() -> None:
    """End every redrawn line left open, so an error printed next starts on its own line
    (``sac: interrupted`` was printed on the progress line)."""
    for line in list(_LINES):
        line.close()


def format_duration(seconds: float) -> str:
    """"42 s", "3 min 05 s", "1 h 02 min"."""
    s = max(0, int(round(seconds)))
    if s < 90:
        return f"{s} s"
    if s < 5400:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


class ProgressLine:
    """One progress indicator: ``label: done/total unit, rate, ETA``.

    Parameters
    ----------
    total : the count at which the work is done (may be changed by ``update(total=...)``).
    label : what is being counted, shown first.
    unit : the counted things ("steps", "trials", "captures").
    stream : default ``sys.stderr``; its ``isatty()`` chooses redrawing or one line per update.
    min_interval_s : least time between two lines when ``stream`` is not a terminal.
    enabled : False makes every call a no-op (``--quiet``).
    clock : seconds, monotonic (tests pass a fake clock).
    """

    def __init__(self, total: int, *, label: str, unit: str = "steps", stream=None,
                 min_interval_s: float = 1.0, enabled: bool = True, clock=time.monotonic):
        self.total, self.label, self.unit = int(total), label, unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.min_interval_s = float(min_interval_s)
        self.clock = clock
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty()) if callable(isatty) else False
        self._start = None  # (time, done) of the first update: the rate is this run's own
        self._last_shown = None
        self._open_line = False
        self.done = 0
        _LINES.add(self)

    def eta_s(self, now: float) -> float | None:
        """Seconds left at this run's rate, None before the rate is known."""
        if self._start is None:
            return None
        t0, d0 = self._start
        if self.done <= d0 or now <= t0:
            return None
        return (self.total - self.done) * (now - t0) / (self.done - d0)

    def text(self, now: float, note: str = "") -> str:
        """The progress line without carriage return or newline."""
        parts = [f"{self.label}: {self.done}/{self.total} {self.unit}"]
        if self.tty:
            filled = int(BAR_WIDTH * self.done / self.total) if self.total else BAR_WIDTH
            parts.insert(0, f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}]")
        elapsed = now - self._start[0] if self._start else 0.0
        if self.done >= self.total:
            parts.append(f"in {format_duration(elapsed)}")
        else:
            eta = self.eta_s(now)
            parts.append("ETA --" if eta is None else f"ETA {format_duration(eta)}")
        if note:
            parts.append(note)
        return "  ".join(parts)

    def update(self, done: int, *, total: int | None = None, note: str = "") -> None:
        """Record that ``done`` of ``total`` are finished and show it (if due)."""
        if total is not None:
            self.total = int(total)
        self.done = int(done)
        if not self.enabled:
            return
        now = self.clock()
        first = self._start is None
        if first:
            self._start = (now, self.done)
        finished = self.done >= self.total
        due = (first or finished or self.tty or self._last_shown is None
               or now - self._last_shown >= self.min_interval_s)
        if not due:
            return
        self._last_shown = now
        line = self.text(now, note)
        if self.tty:
            self.stream.write(f"\r{line}\x1b[K" + ("\n" if finished else ""))
            self._open_line = not finished
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def advance(self, count: int = 1, *, note: str = "") -> None:
        """``update(done + count)``."""
        self.update(self.done + count, note=note)

    def close(self) -> None:
        """End a redrawn line left open (an interrupted run), so later output starts clean."""
        if self.enabled and self.tty and self._open_line:
            self.stream.write("\n")
            self.stream.flush()
            self._open_line = False

    def say(self, message: str) -> None:
        """A message on its own line, not mangled by a redrawn progress line."""
        if not self.enabled:
            return
        if self._open_line:
            self.stream.write("\n")
            self._open_line = False
        self.stream.write(message + "\n")
        self.stream.flush()


def sequencer_progress(line: ProgressLine, *, note=None):
    """An ``on_progress`` callback of the acquisition sequencer drawing ``line``.

    ``note`` : optional ``callable(progress) -> str`` shown after the counts.
    """

    def show(p) -> None:
        line.update(p.done, total=p.total, note=note(p) if note else "")

    return show

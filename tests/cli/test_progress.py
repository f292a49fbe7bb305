"""Progress lines: counts and an ETA from the run's own rate; plain lines off a terminal."""

import io

from engine.cli.progress import ProgressLine, format_duration


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_eta_from_this_runs_rate_and_one_line_per_update_off_a_terminal():
    clock, out = Clock(), io.StringIO()
    line = ProgressLine(10, label="acquire", stream=out, min_interval_s=0, clock=clock)
    line.update(4)  # resumed at step 4: earlier steps do not count in the rate
    clock.t += 6.0
    line.update(7)  # 3 steps in 6 s -> 3 left take 6 s
    clock.t += 6.0
    line.update(10)
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert lines == ["acquire: 4/10 steps  ETA --", "acquire: 7/10 steps  ETA 6 s",
                     "acquire: 10/10 steps  in 12 s"]


def test_off_a_terminal_updates_are_thinned_but_first_and_last_always_shown():
    clock, out = Clock(), io.StringIO()
    line = ProgressLine(100, label="x", unit="trials", stream=out, min_interval_s=1.0, clock=clock)
    for k in range(1, 101):
        clock.t += 0.1
        line.update(k)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("x: 1/100 trials") and lines[-1].startswith("x: 100/100 trials  in")
    assert 9 <= len(lines) <= 12  # 10 s of updates, one line a second


def test_on_a_terminal_one_line_is_redrawn_and_ended():
    clock, out = Clock(), Tty()
    line = ProgressLine(2, label="demo", stream=out, clock=clock)
    line.update(1)
    clock.t += 1
    line.update(2)
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "2/2 steps" in text


def test_quiet_writes_nothing_and_durations_read_naturally():
    out = io.StringIO()
    line = ProgressLine(3, label="q", stream=out, enabled=False)
    line.update(1), line.say("hello"), line.close()
    assert out.getvalue() == ""
    assert [format_duration(s) for s in (4.4, 89, 185, 7300)] == ["4 s", "89 s", "3 min 05 s",
                                                                  "2 h 01 min"]

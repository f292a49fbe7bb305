"""Which pattern each live trial shows: the plan repeated in balanced blocks.

A plan of P patterns is balanced as a whole (each tile lit equally often, pairs decorrelated),
not necessarily in its parts. Live mode cycles through the plan in the same order, block after
block: trial ``t`` shows pattern ``t mod P``. Any W = k P consecutive trials then hold every
pattern exactly k times, so every such window is exactly as balanced as k plans; a window that
is not a multiple of P would hold some patterns once more than others, so live mode refuses it.
Keeping the order also means the trial that leaves a full window was lit by the same pattern
as the one that arrives, which makes the windowed update one pass cheaper
(:mod:`engine.live.window`).
"""

from __future__ import annotations

from engine.errors import SacError


def check_window(window: int, period: int) -> int:
    """``window`` as an int, or SacError unless it is a positive multiple of ``period``."""
    window, period = int(window), int(period)
    if period < 1:
        raise SacError(f"the plan has {period} patterns: live mode needs at least one")
    if window < period or window % period:
        raise SacError(f"window {window} is not a multiple of the plan's {period} trials: "
                       f"a window must hold every pattern equally often (try {max(1, round(window / period)) * period})")
    return window


def pattern_of_trial(trial: int, period: int) -> int:
    """The pattern trial ``trial`` shows in a cyclic schedule of ``period`` patterns."""
    return int(trial) % int(period)

"""How much one more trial changes the confocal estimate: the convergence plot's figure.

After trial t every pixel extracted in it has its extracted mean E1 = S1 / n1 updated by
(I_t - E1_{t-1}) / n1_t; the RMS of that update relative to the RMS of E1 falls roughly as
1 / n1 ~ 1 / (t f) once every pixel has been extracted, and stalls at the noise floor when
further trials stop paying. Computed on one view (the probe camera's) so it costs a few
milliseconds per trial on the acquisition's thread.
"""

from __future__ import annotations

import numpy as np


def relative_change(before: np.ndarray, after: np.ndarray, valid: np.ndarray) -> float:
    """RMS(after - before) / RMS(after) over ``valid`` pixels, as a fraction (nan if none).

    before, after : (rows, cols) float, the estimate before and after a trial.
    valid : (rows, cols) bool, the pixels where both are defined.
    """
    if not valid.any():
        return float("nan")
    a, b = after[valid], before[valid]
    scale = np.sqrt(np.mean(a * a))
    if not scale > 0:
        return float("nan")
    return float(np.sqrt(np.mean((a - b) ** 2)) / scale)


class ConvergenceTracker:
    """Feed it the accumulator after each coded trial; ``update`` returns ``(trials, change)``.

    view : the view whose extracted mean is followed.
    The first trial has no previous estimate: its change is 1.0 (everything is new).
    """

    def __init__(self, view: int):
        self.view = int(view)
        self._previous: np.ndarray | None = None
        self._seen: np.ndarray | None = None

    def update(self, accumulator) -> tuple[int, float]:
        mean = accumulator.extracted_mean()[self.view]
        seen = accumulator.n1 > 0
        if self._previous is None:
            change = 1.0
        else:
            change = relative_change(self._previous, mean, self._seen & seen)
        self._previous, self._seen = mean.copy(), seen
        return accumulator.trial_count, change

"""How far a decoded Gray-code bit stands above the captures' noise.

A camera pixel's value carries shot and read noise, variance ``read_var + gain * level`` (DN^2,
``level`` in DN). A bit decided by comparing two values (a pattern and its inverse, or a
pattern and the pixel's own mid level) is trustworthy when their difference stands several
standard deviations of a *difference of two captures* above zero: its confidence is
``|a - b| / sigma_pair``, ``sigma_pair = sqrt(2 (read_var + gain * level))``. A fixed contrast
(OpenCV's ``whiteThreshold`` 5, a per-pixel ``max - min >= 10``) is too strict in the dark and
too lenient in the bright, where the noise is several times larger.

The noise is measured on the captures themselves (:func:`capture_noise`): two captures of
independent binary patterns (the coarsest column bit and the coarsest row bit) light each
pixel the same way in both wherever both are clearly on or clearly off; there the difference
of the two captures is noise alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import SacError

# chi-square(1) trimmed at its 95th percentile keeps 0.79 of its mean: the trimmed mean of
# squared differences (a few pixels on moving edges) is rescaled by it
_TRIM, _TRIMMED_MEAN = 0.95, 0.7907
MIN_READ_VAR = 0.25  # DN^2: 8-bit quantisation alone (1/12) with margin


@dataclass(frozen=True)
class CaptureNoise:
    """Variance of one capture: ``read_var + gain * level`` (DN^2, level in DN)."""

    read_var: float
    gain: float

    def pair_sigma(self, level) -> np.ndarray:
        """Standard deviation of the difference of two captures at ``level`` (DN)."""
        return np.sqrt(2.0 * (self.read_var + self.gain * np.maximum(np.asarray(level, np.float32), 0)))


def capture_noise(a: np.ndarray, b: np.ndarray, *, lo: np.ndarray, hi: np.ndarray,
                  min_pixels: int = 200) -> CaptureNoise:
    """The captures' noise from two captures ``a``, ``b`` of independent binary patterns.

    Parameters
    ----------
    a, b : (rows, cols) captures (e.g. the most significant column and row bits).
    lo, hi : (rows, cols) each pixel's darkest and brightest value over the whole code (its
        off and on levels).

    Returns
    -------
    CaptureNoise fitted over 8 level bins (a straight line through the binned variances).
    """
    # a sample of ~100k pixels measures a variance to ~1 %; the whole frame is not needed
    step = max(1, int(np.sqrt(np.asarray(a).size / 100_000)))
    a, b, lo, hi = (np.asarray(v)[::step, ::step].astype(np.float32) for v in (a, b, lo, hi))
    mid, amp = (lo + hi) / 2, hi - lo
    # clearly the same state in both: within 5 % of the pixel's amplitude from its on or off level
    same = ((a > mid) == (b > mid)) & (np.abs(a - mid) > 0.45 * amp) & (np.abs(b - mid) > 0.45 * amp) \
        & (amp > 4 * np.sqrt(MIN_READ_VAR))
    level = ((a + b) / 2)[same]
    diff = (a - b)[same]
    if level.size < min_pixels:
        raise SacError(f"Gray-code noise: only {level.size} pixels show the same state in two "
                       "independent patterns (too few lit pixels to measure the noise)")
    edges = np.unique(np.quantile(level, np.linspace(0, 1, 9)))
    levels, variances = [], []
    for l0, l1 in zip(edges[:-1], edges[1:]):
        d = diff[(level >= l0) & (level <= l1)]
        if d.size < min_pixels // 8:
            continue
        d2 = np.sort(d.astype(np.float64) ** 2)[: max(int(_TRIM * d.size), 1)]
        levels.append((l0 + l1) / 2)
        variances.append(d2.mean() / 2 / _TRIMMED_MEAN)
    if len(levels) < 2:
        return CaptureNoise(max(float(np.mean(variances)) if variances else MIN_READ_VAR, MIN_READ_VAR), 0.0)
    gain, read_var = np.polyfit(levels, variances, 1)
    return CaptureNoise(max(float(read_var), MIN_READ_VAR), max(float(gain), 0.0))


def pair_confidence(pos: np.ndarray, neg: np.ndarray, noise: CaptureNoise) -> np.ndarray:
    """(rows, cols) float32 ``|pos - neg| / sigma_pair`` at the pair's mean level."""
    pos = np.asarray(pos, np.float32)
    neg = np.asarray(neg, np.float32)
    return np.abs(pos - neg) / noise.pair_sigma((pos + neg) / 2)

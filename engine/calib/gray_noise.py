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

import math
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


# --- from the noise to the probability of a misread code ------------------------------------
#
# Without inverses a bit is read against the pixel's mid level m = (lo + hi) / 2, lo and hi the
# least and greatest of its K off and K on samples (K ~ half the planes). The bit's evidence is
# d = v - m: noise of variance sigma^2 (the capture's at the mid level) plus that of m, which is
# the mean of two extremes of K samples: var m = v_K sigma^2 / 2, v_K the variance of the
# greatest of K standard normal values (0.34 for K = 10). So sigma_d = sigma sqrt(1 + v_K / 2),
# and in the confidence's units (|2 v - (lo + hi)| / sigma_pair, sigma_pair = sqrt 2 sigma),
# d / sigma_d = confidence / (sqrt 2 sqrt(1 + v_K / 2)).
#
# A bit on its stripe's edge (the projector's and the lens's blur) can have any true level
# between off and on: taking the true offset as unknown (a flat prior over it), the chance that
# it lies on the other side of m given the observed d is Phi(-|d| / sigma_d). That is the
# per-bit misread probability; it overstates the risk of a clean bit (whose true offset is
# +-(hi - lo)/2), which only makes the rule stricter. A code is wrong when any bit is:
# P_code = 1 - prod_b (1 - p_b).


def extreme_variance(count: int) -> float:
    """Variance of the greatest of ``count`` independent standard normal values (numerically,
    from its density ``count phi(x) Phi(x)^(count - 1)``; 1 for one value, 0.344 for 10)."""
    x = np.linspace(-8.0, 8.0, 4001)
    cdf = 0.5 * (1.0 + np.array([math.erf(v / math.sqrt(2.0)) for v in x]))
    pdf = count * np.exp(-x * x / 2) / math.sqrt(2 * math.pi) * cdf ** (count - 1)
    dx = x[1] - x[0]
    mean = float(np.sum(x * pdf) * dx)
    return float(np.sum((x - mean) ** 2 * pdf) * dx)


def confidence_scale(planes: int) -> float:
    """``sigma_d`` in confidence units: a bit's confidence over this is ``|d| / sigma_d``, for a
    mid level from the extremes of ``planes`` planes (about half of them on)."""
    return math.sqrt(2.0) * math.sqrt(1.0 + extreme_variance(max(planes // 2, 1)) / 2.0)


_STEPS_PER_SIGMA, _TABLE_END = 512, 8.0   # Phi(-z) tabulated (numpy has no erfc); Phi(-8) = 6e-16
_TABLE_TAIL = np.array([0.5 * math.erfc(k / _STEPS_PER_SIGMA / math.sqrt(2.0))
                        for k in range(int(_TABLE_END * _STEPS_PER_SIGMA) + 2)], np.float32)


def normal_tail(z: np.ndarray) -> np.ndarray:
    """``Phi(-z)`` for ``z >= 0``, float32, linear between table steps of 1/512 (within 1e-7;
    0 from 8 on)."""
    at = np.asarray(z, np.float32) * np.float32(_STEPS_PER_SIGMA)
    tail = np.zeros(at.shape, np.float32)
    weak = at < _TABLE_END * _STEPS_PER_SIGMA   # a clear bit (most of them) adds nothing
    at = at[weak]
    index = at.astype(np.int32)
    low = _TABLE_TAIL[index]
    tail[weak] = low + (at - index) * (_TABLE_TAIL[index + 1] - low)
    return tail


def code_misread_probability(bit_confidences, *, planes: int) -> np.ndarray:
    """(rows, cols) float32 ``P_code = 1 - prod_b (1 - Phi(-c_b / scale))`` over an iterable of
    (rows, cols) bit confidences ``c_b`` (``scale`` = :func:`confidence_scale` of ``planes``)."""
    inverse_scale = np.float32(1.0 / confidence_scale(planes))
    right = None
    for c in bit_confidences:
        term = 1.0 - normal_tail(np.asarray(c, np.float32) * inverse_scale)
        right = term if right is None else np.multiply(right, term, out=right)
    return 1.0 - right


def accept_at_error_rate(misread: np.ndarray, rate: float) -> tuple[np.ndarray, float]:
    """The pixels to accept so that the expected share of wrong codes among them is at most
    ``rate``: the most certain first, as long as the mean ``P_code`` of those accepted stays
    within it (the expected wrong share of a set is its mean misread probability).

    Returns ((rows, cols) bool accepted, the greatest accepted ``P_code``, -1 if none)."""
    if not 0 < rate < 1:
        raise SacError(f"error_rate={rate}: expected a fraction in (0, 1)")
    order = np.sort(misread, axis=None)
    within = np.cumsum(order) <= rate * np.arange(1, order.size + 1)
    # the running mean grows with each added pixel: `within` is a prefix
    count = int(np.argmin(within)) if not within.all() else order.size
    if count == 0:
        return np.zeros(misread.shape, bool), -1.0
    limit = float(order[count - 1])
    return misread <= limit, limit

"""A smooth, strictly increasing curve through noisy samples: weighted isotonic regression
(pool adjacent violators), then a monotone cubic (Fritsch-Carlson PCHIP) through the centres of
its pooled blocks.

Used for camera responses: OpenCV's Debevec solve is not monotone where few pixels constrain a
code (dark and bright ends), and a running maximum there turns one high outlier into a flat
run that maps many codes to one light. Pooling averages the outlier away with its neighbours,
weighted by how many pixels show each code; the cubic makes the result smooth and strictly
increasing (no two codes map to the same light), and it is linear in log light beyond the
first and last block.
"""

from __future__ import annotations

import numpy as np


def isotonic_blocks(values: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least-squares non-decreasing fit of ``values`` (K,), as blocks.

    Returns (block values (B,) strictly increasing, block lengths (B,) int summing to K).
    """
    vals: list[float] = []
    wts: list[float] = []
    lens: list[int] = []
    for v, w in zip(np.asarray(values, float), np.asarray(weights, float)):
        vals.append(v)
        wts.append(w)
        lens.append(1)
        while len(vals) > 1 and vals[-2] >= vals[-1]:   # pool ties too: strictly increasing
            w2 = wts[-2] + wts[-1]
            v2 = (vals[-2] * wts[-2] + vals[-1] * wts[-1]) / w2
            vals[-2:], wts[-2:], lens[-2:] = [v2], [w2], [lens[-2] + lens[-1]]
    return np.array(vals), np.array(lens, int)


def pchip(x_knots: np.ndarray, y_knots: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Monotone cubic Hermite interpolation (Fritsch-Carlson) through strictly increasing
    knots, extended linearly with the end secants beyond them."""
    xk, yk = np.asarray(x_knots, float), np.asarray(y_knots, float)
    x = np.asarray(x, float)
    h, secant = np.diff(xk), np.diff(yk) / np.diff(xk)
    slope = np.empty_like(yk)
    slope[0], slope[-1] = secant[0], secant[-1]
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    same = secant[:-1] * secant[1:] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = (w1 + w2) / (w1 / secant[:-1] + w2 / secant[1:])
    slope[1:-1] = np.where(same, inner, 0.0)
    i = np.clip(np.searchsorted(xk, x, side="right") - 1, 0, len(xk) - 2)
    t = (x - xk[i]) / h[i]
    y = ((2 * t ** 3 - 3 * t ** 2 + 1) * yk[i] + (t ** 3 - 2 * t ** 2 + t) * h[i] * slope[i]
         + (-2 * t ** 3 + 3 * t ** 2) * yk[i + 1] + (t ** 3 - t ** 2) * h[i] * slope[i + 1])
    y = np.where(x < xk[0], yk[0] + secant[0] * (x - xk[0]), y)
    return np.where(x > xk[-1], yk[-1] + secant[-1] * (x - xk[-1]), y)


def monotone_curve(values: np.ndarray, weights: np.ndarray) -> np.ndarray | None:
    """(K,) smooth strictly increasing fit of ``values`` sampled at 0..K-1 with ``weights``
    (> 0), or None when the isotonic fit is a single block (no increase to follow)."""
    blocks, lengths = isotonic_blocks(values, weights)
    if len(blocks) < 2:
        return None
    ends = np.cumsum(lengths)
    centres = (ends - lengths + ends - 1) / 2.0
    return pchip(centres, blocks, np.arange(len(values), dtype=float))

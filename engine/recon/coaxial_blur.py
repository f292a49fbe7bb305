"""The blur of the coaxial light, measured per camera, and what it takes from the coaxial share.

The estimators remove a coaxial camera's own projector share ``s`` from an off-plane point as
if that projector's pattern reached the point sharp: all of ``s W`` in the trials that extract
the pixel, none in the dark ones. It arrives blurred by the projector's and the camera's optics
and by sampling (coaxial light takes the camera's own ray, so the blur does not depend on the
surface's depth): near a tile edge an extracted pixel receives less than ``s W`` and a dark one
more. On ``blocks`` (8 px tiles, 1 px margins, the grid shifted per trial) that was the whole
off-plane residual left with measured shares: -1.3 to -3.5% of the on-plane signal per camera.

One more probe per virtual projector measures it: the projector lit with a known pattern
``P`` (trial 0's lit mask) over the flood probe gives ``(K * P)(x)`` at every pixel whatever
the surface. A Gaussian ``K`` (one sigma along the columns, one along the rows, reference px)
is fitted to it per camera. Then per trial the accumulator sums ``m_t (K * L_t)`` and
``(1 - L_t)(K * L_t)``: ``kappa(x)``, ``beta(x)``, the parts of ``s W`` an extracted and a dark
pixel receive, used in place of 1 and 0.
"""

from __future__ import annotations

import cv2
import numpy as np

SIGMA_RANGE_PX = (0.3, 6.0)


def blurred(image: np.ndarray, blur_px: tuple[float, float]) -> np.ndarray:
    """(rows, cols) float32 ``image`` blurred by a Gaussian of (sigma cols, sigma rows) px."""
    return cv2.GaussianBlur(np.asarray(image, np.float32), (0, 0), sigmaX=float(blur_px[0]),
                            sigmaY=float(blur_px[1]), borderType=cv2.BORDER_REPLICATE)


def fit_blur_px(ratio: np.ndarray, pattern: np.ndarray, valid: np.ndarray) -> tuple[float, float] | None:
    """(sigma cols, sigma rows) px of the Gaussian that best turns ``pattern`` (rows, cols) into
    ``ratio`` (the patterned probe over the flood probe) over ``valid`` pixels (least squares;
    golden-section search on each axis in turn, three rounds, to 0.02 px); None with fewer than
    100 valid pixels."""
    if np.count_nonzero(valid) < 100:
        return None
    target = np.asarray(ratio, np.float64)[valid]
    blur = [1.0, 1.0]

    def error(axis: int, sigma: float) -> float:
        trial = list(blur)
        trial[axis] = sigma
        return float(np.mean((blurred(pattern, trial)[valid] - target) ** 2))

    golden = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(3):
        for axis in (0, 1):
            a, b = SIGMA_RANGE_PX
            c, d = b - golden * (b - a), a + golden * (b - a)
            fc, fd = error(axis, c), error(axis, d)
            while b - a > 0.02:
                if fc < fd:
                    b, d, fd = d, c, fc
                    c = b - golden * (b - a)
                    fc = error(axis, c)
                else:
                    a, c, fc = c, d, fd
                    d = a + golden * (b - a)
                    fd = error(axis, d)
            blur[axis] = (a + b) / 2.0
    return blur[0], blur[1]


def fit_view_blur_px(pattern_probe: np.ndarray, flood_probe: np.ndarray, pattern: np.ndarray,
                     seen: np.ndarray, saturated: np.ndarray) -> tuple[float, float] | None:
    """The blur of one view's coaxial light from its pattern probe over its flood probe
    ((rows, cols) each), fitted where the view sees (``seen``), the flood probe is not
    ``saturated`` and is above a fifth of its 99th percentile over the seen pixels (dim pixels
    give noisy ratios); all masks (rows, cols) bool."""
    ok = seen & ~saturated & (flood_probe > 0.2 * np.percentile(flood_probe[seen], 99))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ok, pattern_probe / flood_probe, 0.0)
    return fit_blur_px(ratio, pattern, ok)


def coaxial_parts(shape, blurs, kappa_sum, beta_sum, n1: np.ndarray,
                  n0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(kappa, beta), (V, rows, cols) float64: per view with a fitted blur, the mean over its
    extracted (``n1``) and dark (``n0``) trials of the blurred coaxial light's sums; 1 and 0
    elsewhere (no pattern probe: an extracted pixel gets its whole share, a dark one none)."""
    kappa, beta = np.ones(shape), np.zeros(shape)
    if kappa_sum is not None:
        for k, blur in enumerate(blurs):
            if blur is not None:
                kappa[k] = np.where(n1 > 0, kappa_sum[k] / np.maximum(n1, 1), 1.0)
                beta[k] = np.where(n0 > 0, beta_sum[k] / np.maximum(n0, 1), 0.0)
    return kappa, beta


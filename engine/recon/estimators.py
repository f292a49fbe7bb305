"""The design note's coded-aperture estimators, written once, as functions over a sums record.

``../shared/design/confocal-math.md`` is the specification. Whoever accumulates the trials
(``engine.recon.accumulator`` in reference space, ``engine.live`` in camera space over a
sliding window) hands over a :class:`ConfocalSums` and calls the functions here; nothing else
in the engine writes an estimator's formula. Each function computes in the dtype of the
record's means (float64 offline, float32 live), with the fill and the shares cast to
``dtype`` so that nothing is promoted behind the caller's back.

The lit fraction ``f`` of the normalised estimator is, unless given, the one *realised* at
each pixel: ``f(x) = sum_t m_t(x) f_t / n1(x)`` with ``f_t`` the trial's lit fraction outside
the pixel's own tile (:func:`trial_fills`; the tile is lit whenever the pixel is extracted, the
off-plane light comes from the rest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.patterns.fill_model import FillModel

ESTIMATORS = ("normalized", "differential")


def trial_fills(model: FillModel, lit_count: float, size: int) -> tuple[float, float]:
    """``(f_t, g_t)``: the lit fraction of a trial as the off-plane rays of an extracted and of
    a dark pixel see it (``docs/estimators.md``). The rays sample the design's region around
    the pixel (``model.region_px``, default the grid) outside the pixel's own area ``a``; the
    region holds ``model.region_lit_px`` lit pixels (default its share of the trial's
    ``lit_count``). Extracted: the own area is lit, ``f_t = (l - a) / (R - a)``; dark: the
    dark area ``a0`` is not, so every lit pixel lies among the others, ``g_t = l / (R - a0)``
    (``a0 = a`` for a tile). A code that fixes what the rays see (``model.rays_fill``, the
    designed family's 1/2) gives it for both, whatever the trial's count."""
    if model.rays_fill is not None:
        return float(model.rays_fill), float(model.rays_fill)
    region = float(size) if model.region_px is None else min(float(model.region_px), float(size))
    lit = float(lit_count) * region / size if model.region_lit_px is None else float(model.region_lit_px)
    f_t = max(lit - model.own_area_px, 0.0) / (region - model.own_area_px)
    return f_t, min(lit / (region - model.dark_area), 1.0)


@dataclass(frozen=True)
class ConfocalSums:
    """The per-pixel sums of the note, as the estimators read them.

    Attributes
    ----------
    E1, E0 : (V, rows, cols) extracted and dark means (``S1 / n1``, ``S0 / n0``; 0 where the
        count is 0), float64 or float32: the estimators compute in this dtype.
    n1, n0 : (rows, cols) int, trials in which each reference pixel was extracted, dark.
    trials : N.
    lit_sum : sum over the trials of their lit fraction (``mean_fill = lit_sum / N``).
    fx_sum : (rows, cols) float64, ``sum_t m_t f_t`` (``f_t`` from :func:`trial_fills`).
    coaxial : (V,) bool, the views that share a centre with a projector.
    projector_count : M.
    fill_fraction : the lit fraction given by the caller, or None (measured from the trials).
    Sa : optional (V, rows, cols) all-trials sum (for the synthesised floodlit).
    S1 : optional (V, rows, cols) extracted sum (the paper's equations read ``S1 / N``).
    gx_sum : optional (rows, cols) float64, ``sum_t (1 - L_t) g_t``
        (:func:`trial_fills`): the dark trials' realised fill, for the
        differential estimator (None: the differential is ``E1 - E0``).
    """

    E1: np.ndarray
    E0: np.ndarray
    n1: np.ndarray
    n0: np.ndarray
    trials: int
    lit_sum: float
    fx_sum: np.ndarray
    coaxial: np.ndarray
    projector_count: int
    fill_fraction: float | None = None
    Sa: np.ndarray | None = None
    gx_sum: np.ndarray | None = None
    S1: np.ndarray | None = None


def mean_fill(sums: ConfocalSums) -> float:
    """f: the given lit fraction, else the mean lit fraction of the trials."""
    if sums.fill_fraction is not None:
        return float(sums.fill_fraction)
    return sums.lit_sum / sums.trials


def realised_fill(sums: ConfocalSums, *, dtype=np.float64) -> np.ndarray:
    """(rows, cols): the mean ``f_t`` of the trials in which each pixel was extracted
    (``mean_fill`` where it never was), computed in float64 and returned as ``dtype``."""
    f = np.where(sums.n1 > 0, sums.fx_sum / np.maximum(sums.n1, 1), mean_fill(sums))
    return f.astype(dtype, copy=False)


def dark_fill(sums: ConfocalSums) -> np.ndarray:
    """(rows, cols) float64: the mean ``g_t`` of the trials in which each pixel was dark
    (``mean_fill`` where it never was)."""
    return np.where(sums.n0 > 0, sums.gx_sum / np.maximum(sums.n0, 1), mean_fill(sums))


def dark_weight(sums: ConfocalSums, *, dtype=np.float64) -> np.ndarray | None:
    """(rows, cols) ``r = f / g``, the realised fills of the extracted and the dark trials:
    the weight of ``E0`` that leaves an off-plane point at exactly 0 (``docs/estimators.md``);
    None when the record has no dark fill or the caller gave the fill (then ``r = 1``)."""
    if sums.gx_sum is None or sums.fill_fraction is not None:
        return None
    g = dark_fill(sums)
    r = np.divide(realised_fill(sums), g, out=np.ones_like(g), where=g > 0)
    return r.astype(dtype, copy=False)


def estimator_fill(sums: ConfocalSums, *, dtype=np.float64):
    """The ``f`` the normalised estimator subtracts: the given fill (a ``dtype`` scalar), else
    the fill realised at each pixel (:func:`realised_fill`)."""
    if sums.fill_fraction is not None:
        return np.dtype(dtype).type(sums.fill_fraction)
    return realised_fill(sums, dtype=dtype)


def synthesized_floodlit(sums: ConfocalSums) -> np.ndarray:
    """Estimator 3: ``F = Sa / (N f)``, (V, rows, cols) in ``Sa``'s dtype."""
    return sums.Sa / (sums.trials * mean_fill(sums))


def nominal_share(sums: ConfocalSums, *, dtype=np.float64) -> np.ndarray:
    """(V, 1, 1): the coaxial share ``s = 1/M`` of the coaxial views, 0 for the others."""
    s = np.where(sums.coaxial, 1.0 / sums.projector_count, 0.0).astype(dtype)
    return s[:, None, None]


def normalized(sums: ConfocalSums, floodlit: np.ndarray, *, share: np.ndarray,
               kappa: np.ndarray | None = None, dtype=np.float64) -> np.ndarray:
    """Estimator 1, normalised coded aperture: ``C = (E1 - (s kappa + f (1 - s)) F) / (1 - s)``.

    Non-coaxial views (``s = 0``) give ``E1 - f F``. On the plane ``(1 - f) W``, off it 0.

    floodlit : (V, rows, cols) F (measured or :func:`synthesized_floodlit`).
    share : s, (V, rows, cols) or (V, 1, 1) (:func:`nominal_share`, or measured per pixel).
    kappa : optional (V, rows, cols), the part of ``s W`` an extracted pixel receives
        (``engine.recon.coaxial_blur``); None means all of it (1).
    dtype : of the fill (float64 offline, float32 live).
    """
    f = estimator_fill(sums, dtype=dtype)
    own = share if kappa is None else share * kappa
    return (sums.E1 - (own + f * (1 - share)) * floodlit) / (1 - share)


def on_plane_gain(kappa: np.ndarray, fill) -> np.ndarray:
    """``(kappa - f) / (1 - f)``: the share of the normalised estimator's on-plane ``(1 - f) W``
    a pixel gets when every projector's pattern reaches the plane through the blur a coaxial
    pattern probe measured (``kappa``, the blurred lit fraction over the pixel's extracted
    trials, ``coaxial_parts``; 1 without a probe, the gain then 1). Under a fixed grid (a one-set
    designed code) it is periodic with the tiles; shifted grids average it (docs/patterns.md)."""
    return (np.asarray(kappa) - fill) / (1.0 - fill)


def differential(sums: ConfocalSums, *, floodlit: np.ndarray | None = None,
                 share: np.ndarray | None = None, kappa: np.ndarray | None = None,
                 beta: np.ndarray | None = None, dtype=np.float64) -> np.ndarray:
    """Estimator 2, differential: ``D = E1 - r E0``; coaxial views ``(D - s (kappa - r beta) F)
    / (1 - s)`` (``(D - s F) / (1 - s)`` without ``kappa``, ``beta``: the parts of ``s W`` an
    extracted and a dark pixel receive). On the plane W, off it 0.

    ``r = f / g`` (:func:`dark_weight`) is the ratio of the fills realised in the pixel's
    extracted and dark trials: 1 for an idealised random design, ``(K - 1) / K`` for a design
    lighting exactly K of T tiles per trial, 0 for a scan, whose off-plane bias ``-(1-s) W /
    (T - 1)`` it removes; 1 when the record has no dark fill.
    floodlit and share (as in :func:`normalized`) are needed only when a view is coaxial;
    only the coaxial views of ``floodlit`` are read.
    """
    r = dark_weight(sums, dtype=dtype)
    D = sums.E1 - sums.E0 if r is None else sums.E1 - r * sums.E0
    for k in np.flatnonzero(sums.coaxial):
        if kappa is None:
            coaxial_part = share[k]
        else:
            coaxial_part = share[k] * (kappa[k] - (beta[k] if r is None else r * beta[k]))
        D[k] = (D[k] - coaxial_part * floodlit[k]) / (1 - share[k])
    return D


def paper_eq1(sums: ConfocalSums, floodlit: np.ndarray) -> np.ndarray:
    """The paper's eq. (1) literally: ``I_trials - F/4`` with ``I_trials = S1 / N`` (on the
    plane ``W/4`` at f = 1/2, the factor the note describes)."""
    return sums.S1 / sums.trials - floodlit / 4.0


def paper_eq2(sums: ConfocalSums, floodlit: np.ndarray) -> np.ndarray:
    """The paper's eq. (2) literally: ``(M+1)/(M-1) (M/(M+1) I_trials - F/4)``."""
    M = sums.projector_count
    return (M + 1) / (M - 1) * (M / (M + 1) * (sums.S1 / sums.trials) - floodlit / 4.0)


def valid_pixels(sums: ConfocalSums, estimator: str, *, seen: np.ndarray,
                 floodlit_ok: np.ndarray | bool = True) -> np.ndarray:
    """(V, rows, cols) bool: where ``estimator`` means something. ``seen``: the camera sees the
    pixel (and nothing there saturated); ``floodlit_ok``: F and the share are good there
    (every view for the normalised estimator, the coaxial views for the differential one).
    Both need the pixel extracted at least once, the differential also dark once."""
    counted = sums.n1 > 0
    if estimator == "normalized":
        return seen & counted & floodlit_ok
    counted &= sums.n0 > 0   # on the (rows, cols) counts: one pass over the views below
    valid = seen & counted
    if sums.coaxial.any() and floodlit_ok is not True:
        valid &= ~sums.coaxial[:, None, None] | floodlit_ok
    return valid

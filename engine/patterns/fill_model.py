"""What an off-plane point's rays see of a design's trial, by the design's construction.

The estimators subtract from an extracted (or dark) pixel the light its off-plane rays receive
from the rest of the pattern (``docs/estimators.md``, "Realised fills"). Which part of the
pattern that is, and how much of it is lit, is a property of the design: a tile is lit whenever
a pixel in it is extracted (``own_area_px``); a spot lattice spaced beyond the rays' reach keeps
every other tile the rays can land on dark (``region_px`` = a lattice cell of ``s**2`` tiles
holding ``region_lit_px`` = one lit tile in every trial); a correlated (sinuous) pattern lights
the neighbourhood of a lit pixel more often than the rest (its correlation area, measured from
the trials). Orthogonal codes (the designed family) fix it outright: over a pixel's extracted
trials, and over its dark ones, every tile of another colour is lit in exactly half
(``rays_fill``), while the trial's lit count also holds the pixel's whole colour class, lit with
it: the count would overstate it by about ``1 / (2 K)`` for ``K`` colours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FillModel:
    """own_area_px : area lit together with an extracted pixel (its tile, or a correlated
    pattern's correlation area; 0: none). region_px : the area around a pixel that its
    off-plane rays sample (None: the whole grid). region_lit_px : lit pixels in that region in
    every trial, by construction (None: the trial's lit fraction of it). dark_area_px : the
    area kept dark with a dark pixel (None: ``own_area_px``; a tile is both). rays_fill : the
    lit fraction the rays see, summed over a pixel's extracted trials and over its dark ones, by
    the code's construction (None: from each trial's lit count, as above)."""

    own_area_px: float = 0.0
    region_px: float | None = None
    region_lit_px: float | None = None
    dark_area_px: float | None = None
    rays_fill: float | None = None

    @property
    def dark_area(self) -> float:
        return self.own_area_px if self.dark_area_px is None else float(self.dark_area_px)


def measured_fill_model(trials, *, radius_px: int) -> FillModel:
    """The own areas of a correlated (untiled) design, measured from ``trials`` (an iterable
    of its ``(lit, extract)`` masks), for off-plane rays landing beyond ``radius_px`` (along
    rows or columns) of their pixel.

    Per trial of ``l`` lit pixels on a grid of ``A``: an extracted pixel's window of Chebyshev
    radius ``R`` (clipped by the grid: ``n`` pixels) holds ``S`` lit pixels on average, so its
    far rays see ``(l - S) / (A - n)`` lit; a dark pixel's holds ``S0``: ``(l - S0) / (A - n0)``.
    The own areas that give those fractions through ``(l - a) / (A - a)`` and ``l / (A - a0)``
    (``docs/estimators.md``)::

        a  = (S A - l n) / (A - n - l + S),      a0 = (l n0 - A S0) / (l - S0)

    For a tile of area ``a`` inside the window (lit with an extracted pixel, dark with a dark
    one, the rest at the trial's rate) both give ``a`` back.
    """
    import cv2

    size = 2 * int(radius_px) + 1
    sums = np.zeros(8)   # S n l count (extracted), S0 n0 l count (dark), summed over pixels
    area = 0.0
    for lit, extract in trials:
        lit = np.asarray(lit, bool)
        window = lambda image: cv2.boxFilter(image, cv2.CV_64F, (size, size), normalize=False,
                                             borderType=cv2.BORDER_CONSTANT)
        lit_near = window(lit.astype(np.float64))
        near = window(np.ones(lit.shape))
        count = lit.sum()
        for k, mask in enumerate((np.asarray(extract, bool), ~lit)):
            pixels = mask.sum()
            sums[4 * k:4 * k + 4] += (lit_near[mask].sum(), near[mask].sum(), count * pixels, pixels)
        area = float(lit.size)
    # every mean over the same pixels (a trial that lights more has more extracted pixels)
    S, n, l = sums[:3] / sums[3]
    S0, n0, l0 = sums[4:7] / sums[7]
    return FillModel((S * area - l * n) / (area - n - l + S),
                     dark_area_px=(l0 * n0 - area * S0) / (l0 - S0))

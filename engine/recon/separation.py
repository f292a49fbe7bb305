"""Direct/global separation from the same coded trials (Nayar et al., SIGGRAPH 2006).

With high-frequency binary illumination of lit fraction f, a pixel's extracted mean is
``E1 = direct + f global`` and its dark mean ``E0 = f global``, so ``direct = E1 - E0`` and
``global = E0 / f``. On the synthetic focal plane "direct" is the light that reached the
point through its own tile (the confocal part: the differential estimator) and "global" all the
rest (off-plane surfaces, scattering, interreflection).
"""

from __future__ import annotations

from dataclasses import dataclass

from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.estimate import Estimate, make_estimate


@dataclass(frozen=True)
class Separation:
    """Per-view direct and global images, each an :class:`Estimate` (V, rows, cols)."""

    direct: Estimate
    global_: Estimate


def separate_direct_global(acc: ConfocalAccumulator) -> Separation:
    """Direct = E1 - E0, global = E0 / f, per view, from the accumulator's trials.

    Valid where the pixel was both extracted and dark at least once and never saturated.
    Coaxial views are not corrected: their direct part includes the coaxial share s W of
    off-plane points (use ``acc.differential()`` for the corrected confocal image).
    """
    E1, E0 = acc.extracted_mean(), acc.dark_mean()
    valid = acc.extracted_valid() & acc.dark_valid()
    sat = acc.saturated_trials.copy()
    return Separation(direct=make_estimate(E1 - E0, valid, sat),
                      global_=make_estimate(E0 / acc.fill_fraction, valid, sat))

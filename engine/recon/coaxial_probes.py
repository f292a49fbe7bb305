"""The coaxial probes' bookkeeping: what the accumulator keeps of a coaxial camera's own light.

A coaxial camera shares its centre with one virtual projector, so a share ``s`` of every
off-plane point's light is its own projector's pattern (``../shared/design/confocal-math.md``).
Two probe trials measure it: the flood probe (only that projector lit) gives
``s = I_coax / F`` per pixel (:meth:`CoaxialProbes.share`), and the pattern probe (the projector
lit with a known pattern, after its flood probe) fits the blur of that light per view
(``engine.recon.coaxial_blur``); from then on every coded trial adds its blurred lit mask over
the extracted and the dark pixels, the sums behind ``kappa`` and ``beta``
(:meth:`CoaxialProbes.parts`). The estimators take ``s``, ``kappa`` and ``beta`` from here.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from engine.errors import SacError
from engine.recon.coaxial_blur import blurred, coaxial_parts, fit_view_blur_px
from engine.recon.estimate import Estimate


class CoaxialProbes:
    """Probe sums of V rectified views.

    Parameters
    ----------
    shape : (V, rows, cols) of the rectified views.
    coaxial : (V,) bool, which views' cameras share a centre with a projector.
    """

    def __init__(self, shape: tuple[int, int, int], coaxial: np.ndarray):
        self.shape, self.coaxial = shape, coaxial
        self.flood_sum = np.zeros(shape, np.float64)
        self.flood_count = np.zeros(shape[0], np.int32)
        self.saturated = np.zeros(shape, bool)  # OR of the flood probes' saturation masks
        # per view None, or the fitted blur (sigma cols, sigma rows) px; with one fitted, the
        # running sums of m_t (K * L_t) and (1 - L_t)(K * L_t)
        self._blur: list[tuple[float, float] | None] = [None] * shape[0]
        self._kappa_sum: np.ndarray | None = None
        self._beta_sum: np.ndarray | None = None

    def add_flood(self, data: np.ndarray, *, views: Sequence[int] | None = None,
                  saturated: np.ndarray | None = None) -> None:
        """Add a flood probe: ``data`` (V, rows, cols) float32 checked views, the coaxial
        projector of ``views`` lit alone (default every coaxial view); other views ignored."""
        what = "coaxial probe"
        idx = np.flatnonzero(self.coaxial) if views is None else np.asarray(views, int)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= self.shape[0]:
            raise SacError(f"{what}: views {list(idx)} must name coaxial views among 0.."
                           f"{self.shape[0] - 1}")
        if not self.coaxial[idx].all():
            raise SacError(f"{what}: view(s) {list(idx[~self.coaxial[idx]])} are not coaxial")
        self.flood_sum[idx] += data[idx]
        self.flood_count[idx] += 1
        if saturated is not None:
            self.saturated[idx] |= saturated[idx]

    def add_pattern(self, data: np.ndarray, pattern: np.ndarray, *, views: Sequence[int],
                    seen: np.ndarray, trials: int) -> None:
        """Add a pattern probe: fits the blur of each of ``views``' coaxial light from
        ``data`` (V, rows, cols) over its flood probe; ``seen`` (V, rows, cols) bool, the
        pixels each camera sees; ``trials``, the coded trials added so far (must be 0)."""
        what = "coaxial pattern probe"
        if trials:
            raise SacError(f"{what}: it must come before the coded trials ({trials} added)")
        idx = np.asarray(views, int)
        if idx.size == 0 or np.any(self.flood_count[idx] == 0):
            raise SacError(f"{what}: views {list(idx)} need their flood probe first")
        pattern = np.asarray(pattern, np.float32)
        for k in idx:
            self._blur[k] = fit_view_blur_px(data[k], self.flood_sum[k] / self.flood_count[k],
                                             pattern, seen[k], self.saturated[k])
        if self._kappa_sum is None:
            self._kappa_sum = np.zeros(self.shape, np.float64)
            self._beta_sum = np.zeros(self.shape, np.float64)

    def add_trial(self, lit: np.ndarray, extract: np.ndarray) -> None:
        """Add a coded trial's masks (rows, cols) bool to the blurred-light sums (nothing
        without a pattern probe)."""
        if self._kappa_sum is None:
            return
        done: dict = {}
        for k, blur in enumerate(self._blur):
            if blur is not None:
                if blur not in done:
                    done[blur] = blurred(lit, blur)
                self._kappa_sum[k] += done[blur] * extract
                self._beta_sum[k] += done[blur] * ~lit

    @property
    def blur_px(self) -> list[tuple[float, float] | None]:
        """Per view, the fitted blur of its coaxial light (sigma cols, rows px), or None."""
        return list(self._blur)

    def parts(self, n1: np.ndarray, n0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(kappa, beta), (V, rows, cols) float64, given the trials' counts ``n1``, ``n0``
        (rows, cols): the part of the coaxial share an extracted and a dark pixel receive on
        average (1 and 0 without a pattern probe)."""
        return coaxial_parts(self.shape, self._blur, self._kappa_sum, self._beta_sum, n1, n0)

    def share(self, floodlit: Callable[[], Estimate], *,
              projector_count: int) -> tuple[np.ndarray, np.ndarray]:
        """s per view and pixel: I_coax / F where a flood probe exists, else 1/M
        (``projector_count``); ``floodlit()`` gives F, asked only when a probe exists.

        Returns ((V, rows, cols) float64 share, (V, rows, cols) bool valid). Non-coaxial views
        get s = 0.
        """
        s = np.zeros(self.shape, np.float64)
        valid = np.ones(self.shape, bool)
        s[self.coaxial] = 1.0 / projector_count
        probed = self.flood_count > 0
        if probed.any():
            F = floodlit()
            with np.errstate(divide="ignore", invalid="ignore"):
                measured = (self.flood_sum[probed] / self.flood_count[probed, None, None]
                            / F.image[probed])
            ok = F.valid[probed] & np.isfinite(measured) & (measured >= 0) & (measured < 0.99)
            s[probed] = np.where(ok, measured, 0.0)
            valid[probed] = ok & ~self.saturated[probed]
        return s, valid

    # what-ifs (bench/bench_coaxial_share.py compares the estimators with and without each part)
    def forget_blur(self) -> None:
        """Take the coaxial light as sharp from now on (kappa 1, beta 0), as without a pattern
        probe; the fitted blurs stay in ``blur_px``."""
        self._kappa_sum = self._beta_sum = None

    def forget_flood(self, views: np.ndarray) -> None:
        """Drop the flood probes of ``views`` (indices, a slice or a (V,) bool mask): their share
        becomes 1/M."""
        self.flood_count[views] = 0

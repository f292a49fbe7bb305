"""Streaming accumulation of confocal trials and the estimators of the design note.

``../shared/design/confocal-math.md`` is the specification. Trials arrive one at a time as
rectified views ``I_t`` (V, rows, cols) with the trial's lit mask ``L_t`` and extraction mask
``m_t`` (rows, cols) in reference coordinates; the accumulator keeps, per view,

    n1 = sum m_t,  n0 = sum (1 - L_t),  S1 = sum m_t I_t,  S0 = sum (1 - L_t) I_t,  Sa = sum I_t

(n1 and n0 depend only on the masks, so they are stored once for all views; Sa is kept as
S1 + S0 + Sm with Sm the sum over the margins, lit but not extracted, so that trials without
margins cost two passes over the views instead of three), plus the measured
floodlit view F and, optionally, the coaxial probes (``engine.recon.coaxial_probes``: the
coaxial projector lit alone, flooded or patterned). Memory does not depend on the number of
trials. Every estimator can be asked for at any moment.

``f`` is the *lit* fraction of the patterns (mean of L_t), measured from the masks unless given.
The accumulator also keeps ``sum_t m_t f_t`` (one more (rows, cols) sum) for the lit fraction
realised at each pixel, ``f_t`` leaving out the pixel's own tile (``own_area_px``): a design
whose trials light a little more or less than nominal (random tiles: 0.5025 for 0.5) leaves no
off-plane bias, nor does the exact column overlap of an S-matrix (Hadamard) design.

The formulas are ``engine.recon.estimators``'; :meth:`ConfocalAccumulator.sums` hands them the
record of the sums.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.recon import estimators
from engine.recon.coaxial_probes import CoaxialProbes
from engine.recon.estimate import Estimate, make_estimate
from engine.patterns.fill_model import FillModel
from engine.recon.estimators import ConfocalSums, trial_fills

_FLOODLIT_SOURCES = ("auto", "measured", "synthesized")


def _as_mask(mask, shape_rc, what: str) -> np.ndarray:
    mask = np.asarray(mask)
    if mask.shape != tuple(shape_rc):
        raise SacError(f"{what} has shape {mask.shape}, expected {tuple(shape_rc)} "
                       "(reference rows, cols)")
    if mask.dtype != bool:
        if not np.isin(mask, (0, 1)).all():
            raise SacError(f"{what} must be a boolean mask (or 0/1)")
        mask = mask.astype(bool)
    return mask


@dataclass(frozen=True)
class TrialMasks:
    """A trial's masks, checked: lit and extract (rows, cols) bool, and uint8 views for cv2
    (margin_u8 None when the trial has no margin)."""

    lit: np.ndarray
    extract: np.ndarray
    extract_u8: np.ndarray
    dark_u8: np.ndarray
    margin_u8: np.ndarray | None


class ConfocalAccumulator:
    """Running sums of coded (or scanned) trials for V rectified views.

    Parameters
    ----------
    views_shape : (V, rows, cols) of the rectified views.
    projector_count : M, the number of virtual projectors (for the coaxial share s = 1/M).
    coaxial : (V,) bool, which cameras share a centre with a projector (default none).
    camera_valid : optional (V, rows, cols) bool, pixels each camera sees (``RectifyPlan.valid``).
    fill_fraction : the lit fraction f; default the mean of the lit masks seen so far (and
        the per-pixel realised fraction in the normalised estimator).
    own_area_px : pixels lit together with an extracted pixel by construction (its tile,
        ``tile_px ** 2``), left out of each trial's lit fraction for the realised fill.
    fill_model : the design's whole :class:`~engine.patterns.fill_model.FillModel`
        (``PatternSequence.fill_model``), instead of ``own_area_px``.
    dtype : float32 (default, fast) or float64 for the sums.
    """

    def __init__(self, views_shape: Sequence[int], *, projector_count: int,
                 coaxial: Sequence[bool] | None = None, camera_valid: np.ndarray | None = None,
                 fill_fraction: float | None = None, dtype=np.float32, own_area_px: float = 0.0,
                 fill_model: FillModel | None = None):
        shape = tuple(int(v) for v in views_shape)
        if len(shape) != 3 or min(shape) < 1:
            raise SacError(f"views_shape must be (V, rows, cols) with positive sizes, got {shape}")
        if int(projector_count) < 2:
            raise SacError(f"projector_count={projector_count}: confocal imaging needs M >= 2")
        if fill_fraction is not None and not 0.0 < float(fill_fraction) < 1.0:
            raise SacError(f"fill_fraction={fill_fraction} must be strictly between 0 and 1")
        if np.dtype(dtype) not in (np.float32, np.float64):
            raise SacError(f"dtype={dtype}: the sums are float32 or float64")
        self.shape = shape
        self.projector_count = int(projector_count)
        self.coaxial = np.zeros(shape[0], bool) if coaxial is None else np.asarray(coaxial, bool)
        if self.coaxial.shape != (shape[0],):
            raise SacError(f"coaxial has {self.coaxial.size} entries, expected one per view "
                           f"({shape[0]})")
        if camera_valid is None:
            camera_valid = np.ones(shape, bool)
        self.camera_valid = _as_mask(camera_valid, shape, "camera_valid")
        self._fill = None if fill_fraction is None else float(fill_fraction)
        self._S1, self._S0, self._Sm = (np.zeros(shape, dtype) for _ in range(3))
        self._n1 = np.zeros(shape[1:], np.int32)
        self._n0 = np.zeros(shape[1:], np.int32)
        self._fx_sum = np.zeros(shape[1:], np.float64)  # sum_t m_t f_t
        self._gx_sum = np.zeros(shape[1:], np.float64)  # sum_t (1 - L_t) g_t
        if fill_model is not None and own_area_px:
            raise SacError("give own_area_px or fill_model, not both")
        model = FillModel(float(own_area_px)) if fill_model is None else fill_model
        if not 0.0 <= model.own_area_px < min(shape[1] * shape[2], model.region_px or np.inf):
            raise SacError(f"own_area_px={model.own_area_px} must be in [0, the area its light is "
                           "drawn from)")
        self._fill_model = model
        self._sat_trials = np.zeros(shape, bool)
        self._trials = 0
        self._lit_sum = 0.0
        self._F_sum = np.zeros(shape, np.float64)
        self._F_count = 0
        self._sat_F = np.zeros(shape, bool)
        self.probes = CoaxialProbes(shape, self.coaxial)

    @classmethod
    def for_calibration(cls, calibration: Calibration, *, camera_valid: np.ndarray | None = None,
                        fill_fraction: float | None = None, dtype=np.float32,
                        own_area_px: float = 0.0,
                        fill_model: FillModel | None = None) -> "ConfocalAccumulator":
        """An accumulator for every camera of ``calibration`` (coaxial flags from the cameras)."""
        coaxial = [cam.coaxial_with is not None for cam in calibration.cameras]
        return cls((len(calibration.cameras), *calibration.ref_shape_rc),
                   projector_count=len(calibration.projectors), coaxial=coaxial,
                   camera_valid=camera_valid, fill_fraction=fill_fraction, dtype=dtype,
                   own_area_px=own_area_px, fill_model=fill_model)

    # input ------------------------------------------------------------------------------
    def _check_views(self, views, what: str) -> np.ndarray:
        views = np.asarray(views)
        if views.shape != self.shape:
            raise SacError(f"{what}: rectified views have shape {views.shape}, expected "
                           f"{self.shape} (views, rows, cols)")
        if views.dtype != np.float32:
            views = views.astype(np.float32)
        # one reduction instead of an elementwise test: any NaN or inf makes the sum non-finite
        if not np.isfinite(views.sum()):
            bad = int(np.argmax(~np.isfinite(views).reshape(views.shape[0], -1).all(axis=1)))
            raise SacError(f"{what}: view {bad} holds non-finite values (NaN or inf)")
        return views

    def _check_saturated(self, saturated, what: str) -> np.ndarray | None:
        if saturated is None:
            return None
        return _as_mask(saturated, self.shape, f"{what}: saturated")

    def add_trial(self, rectified: np.ndarray, *, lit: np.ndarray, extract: np.ndarray,
                  saturated: np.ndarray | None = None) -> None:
        """Add one trial.

        Parameters
        ----------
        rectified : (V, rows, cols) float32 linear views of the trial.
        lit : (rows, cols) bool, the pattern as lit (with margins), L_t.
        extract : (rows, cols) bool, the extraction mask m_t (must lie inside ``lit``).
        saturated : optional (V, rows, cols) bool, pixels saturated in this trial.
        """
        views = self._check_views(rectified, self.next_trial_name)
        masks = self.prepare_trial(lit=lit, extract=extract)
        sat = self._check_saturated(saturated, self.next_trial_name)
        for k in range(self.shape[0]):
            self.accumulate_view(k, views[k], masks)
        self.finish_trial(masks, saturated=sat)

    # the three steps of add_trial, public so that a caller can rectify and accumulate view by
    # view while the data is in cache (engine.recon.stream); views are independent, so
    # accumulate_view may run concurrently for different k.
    @property
    def next_trial_name(self) -> str:
        return f"trial {self._trials}"

    def prepare_trial(self, *, lit: np.ndarray, extract: np.ndarray) -> TrialMasks:
        """Check the masks of the next trial and convert them for accumulation."""
        what = self.next_trial_name
        lit = _as_mask(lit, self.shape[1:], f"{what}: lit mask")
        extract = _as_mask(extract, self.shape[1:], f"{what}: extract mask")
        if (extract & ~lit).any():
            raise SacError(f"{what}: extract mask has pixels outside the lit mask "
                           "(extraction must be the lit tiles shrunk by their margin)")
        dark = ~lit
        margin = lit & ~extract
        return TrialMasks(lit, extract, np.ascontiguousarray(extract).view(np.uint8),
                          dark.view(np.uint8), margin.view(np.uint8) if margin.any() else None)

    def accumulate_view(self, k: int, view: np.ndarray, masks: TrialMasks) -> None:
        """Add view ``k`` (rows, cols) float32 (or uint16) of the trial being added."""
        # cv2.accumulate: masked in-place sums without temporaries
        cv2.accumulate(view, self._S1[k], mask=masks.extract_u8)
        cv2.accumulate(view, self._S0[k], mask=masks.dark_u8)
        if masks.margin_u8 is not None:
            cv2.accumulate(view, self._Sm[k], mask=masks.margin_u8)

    def finish_trial(self, masks: TrialMasks, *, saturated: np.ndarray | None = None) -> None:
        """Count the trial once all its views were accumulated."""
        self._n1 += masks.extract
        self._n0 += ~masks.lit
        if saturated is not None:
            self._sat_trials |= saturated
        count = float(np.count_nonzero(masks.lit))
        f_t, g_t = trial_fills(self._fill_model, count, masks.lit.size)
        self._fx_sum += f_t * masks.extract
        self._gx_sum += g_t * ~masks.lit
        self.probes.add_trial(masks.lit, masks.extract)
        self._lit_sum += count / masks.lit.size
        self._trials += 1

    def load_sums(self, *, S1: np.ndarray, S0: np.ndarray, Sa: np.ndarray, n1: np.ndarray,
                  n0: np.ndarray, trials: int, lit_sum: float,
                  saturated: np.ndarray | None = None, fx_sum: np.ndarray | None = None,
                  gx_sum: np.ndarray | None = None) -> None:
        """Replace the coded-trial state by sums accumulated elsewhere (engine.live keeps them
        in camera space and rectifies them only when an image is wanted).

        S1, S0, Sa : (V, rows, cols) extracted, dark and all-trials sums; n1, n0 : (rows, cols)
        counts; trials : N; lit_sum : sum over the trials of their lit fraction; fx_sum, gx_sum :
        optional (rows, cols) sums of m_t f_t and (1 - L_t) g_t (``engine.recon.estimators``;
        default: every pixel at the mean lit fraction).
        """
        for name, arr in (("S1", S1), ("S0", S0), ("Sa", Sa)):
            if np.shape(arr) != self.shape:
                raise SacError(f"load_sums: {name} has shape {np.shape(arr)}, expected {self.shape}")
        self._S1[...] = S1
        self._S0[...] = S0
        self._Sm[...] = np.asarray(Sa) - self._S1 - self._S0
        self._n1[...] = n1
        self._n0[...] = n0
        self._trials = int(trials)
        self._lit_sum = float(lit_sum)
        self._fx_sum[...] = (np.asarray(n1, np.float64) * (float(lit_sum) / max(int(trials), 1))
                             if fx_sum is None else fx_sum)
        self._gx_sum[...] = (np.asarray(n0, np.float64) * (float(lit_sum) / max(int(trials), 1))
                             if gx_sum is None else gx_sum)
        self._sat_trials[...] = False if saturated is None else saturated

    def add_floodlit(self, rectified: np.ndarray, *, saturated: np.ndarray | None = None) -> None:
        """Add the floodlit trial (every projector fully on); repeated calls are averaged."""
        what = f"floodlit trial {self._F_count}"
        views = self._check_views(rectified, what)
        sat = self._check_saturated(saturated, what)
        self._F_sum += views
        self._F_count += 1
        if sat is not None:
            self._sat_F |= sat

    def add_coaxial_probe(self, rectified: np.ndarray, *, views: Sequence[int] | None = None,
                          saturated: np.ndarray | None = None) -> None:
        """Add a probe trial with only the coaxial projector lit, for the measured share s.

        ``views`` lists the views whose coaxial projector was the one lit (default every
        coaxial view); other views of ``rectified`` are ignored.
        """
        what = "coaxial probe"
        data = self._check_views(rectified, what)
        self.probes.add_flood(data, views=views, saturated=self._check_saturated(saturated, what))

    def add_coaxial_pattern_probe(self, rectified: np.ndarray, pattern: np.ndarray, *,
                                  views: Sequence[int]) -> None:
        """Add the coaxial projector of ``views`` lit with ``pattern`` (rows, cols) alone, after
        its flood probe and before any trial: fits each view's coaxial blur
        (``engine.recon.coaxial_blur``), used by the estimators from the next trial on."""
        data = self._check_views(rectified, "coaxial pattern probe")
        self.probes.add_pattern(data, pattern, views=views, seen=self.camera_valid,
                                trials=self._trials)

    @property
    def coaxial_blur_px(self) -> list[tuple[float, float] | None]:
        """Per view, the fitted blur of its coaxial light (sigma cols, rows px), or None."""
        return self.probes.blur_px

    def coaxial_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """(kappa, beta), (V, rows, cols) float64: the part of the coaxial share an extracted
        and a dark pixel receive on average (1 and 0 without a pattern probe)."""
        return self.probes.parts(self._n1, self._n0)

    # state ------------------------------------------------------------------------------
    @property
    def trial_count(self) -> int:
        return self._trials

    @property
    def n1(self) -> np.ndarray:
        """(rows, cols) int32, trials in which each reference pixel was extracted."""
        return self._n1

    @property
    def n0(self) -> np.ndarray:
        """(rows, cols) int32, trials in which each reference pixel was dark."""
        return self._n0

    @property
    def fill_fraction(self) -> float:
        """f: the given lit fraction, else the mean lit fraction of the trials so far."""
        if self._fill is not None:
            return self._fill
        self._require_trials("the fill fraction")
        return self._lit_sum / self._trials

    @property
    def own_area_px(self) -> float:
        return self._fill_model.own_area_px

    @property
    def fill_model(self) -> FillModel:
        return self._fill_model

    @property
    def has_floodlit(self) -> bool:
        return self._F_count > 0

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """The accumulator's state arrays (their sizes never depend on the trial count)."""
        return {"S1": self._S1, "S0": self._S0, "Sm": self._Sm, "n1": self._n1, "n0": self._n0,
                "fx_sum": self._fx_sum, "gx_sum": self._gx_sum,
                "sat_trials": self._sat_trials, "F_sum": self._F_sum,
                "probe_sum": self.probes.flood_sum, "sat_F": self._sat_F,
                "sat_probe": self.probes.saturated}

    def realised_fill(self) -> np.ndarray:
        """(rows, cols) float64: the mean lit fraction of the trials in which each pixel was
        extracted (``fill_fraction`` where it never was)."""
        self._require_trials("the realised fill")
        return estimators.realised_fill(self.sums(all_trials=False))

    def _require_trials(self, what: str) -> None:
        if self._trials == 0:
            raise SacError(f"no coded trials were added: add at least one trial before asking "
                           f"for {what}")

    def extracted_valid(self) -> np.ndarray:
        """(V, rows, cols) bool: seen by the camera and extracted in at least one trial."""
        return self.camera_valid & (self._n1 > 0)

    def dark_valid(self) -> np.ndarray:
        """(V, rows, cols) bool: seen by the camera and dark in at least one trial."""
        return self.camera_valid & (self._n0 > 0)

    @property
    def saturated_trials(self) -> np.ndarray:
        """(V, rows, cols) bool, OR of the coded trials' saturation masks."""
        return self._sat_trials

    # building blocks --------------------------------------------------------------------
    def all_trials_sum(self) -> np.ndarray:
        """Sa = sum_t I_t, (V, rows, cols) float64."""
        return self._S1.astype(np.float64) + self._S0 + self._Sm

    def extracted_mean(self) -> np.ndarray:
        """E1 = S1 / n1, (V, rows, cols) float64 (0 where never extracted)."""
        self._require_trials("the extracted mean E1")
        return self._S1 / np.maximum(self._n1, 1)

    def dark_mean(self) -> np.ndarray:
        """E0 = S0 / n0, (V, rows, cols) float64 (0 where never dark)."""
        self._require_trials("the dark mean E0")
        return self._S0 / np.maximum(self._n0, 1)

    def sums(self, *, all_trials: bool = True) -> ConfocalSums:
        """The estimators' record of the sums so far (float64 means; ``Sa`` unless
        ``all_trials`` is False)."""
        return ConfocalSums(self.extracted_mean(), self.dark_mean(), self._n1, self._n0,
                            self._trials, self._lit_sum, self._fx_sum, self.coaxial,
                            self.projector_count, self._fill,
                            self.all_trials_sum() if all_trials else None, self._gx_sum, self._S1)

    def measured_floodlit(self) -> Estimate:
        """The floodlit trial F as measured."""
        if not self.has_floodlit:
            raise SacError("no floodlit trial was added (add_floodlit), and the estimator "
                           "was asked for the measured floodlit")
        return make_estimate(self._F_sum / self._F_count, self.camera_valid.copy(), self._sat_F)

    def synthesized_floodlit(self) -> Estimate:
        """F estimated from the trials alone: Sa / (N f)."""
        self._require_trials("the synthesized floodlit")
        image = estimators.synthesized_floodlit(self.sums())
        return make_estimate(image, self.camera_valid.copy(), self._sat_trials)

    def floodlit(self, source: str = "auto") -> Estimate:
        """F: ``"measured"``, ``"synthesized"`` or ``"auto"`` (measured when it exists)."""
        if source not in _FLOODLIT_SOURCES:
            raise SacError(f"floodlit source {source!r} must be one of {_FLOODLIT_SOURCES}")
        if source == "measured" or (source == "auto" and self.has_floodlit):
            return self.measured_floodlit()
        return self.synthesized_floodlit()

    def coaxial_share(self, *, floodlit: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """s per view and pixel: I_coax / F where a probe exists, else 1/M.

        Returns ((V, rows, cols) float64 share, (V, rows, cols) bool valid). Non-coaxial views
        get s = 0.
        """
        return self.probes.share(lambda: self.floodlit(floodlit),
                                 projector_count=self.projector_count)

    # estimators -------------------------------------------------------------------------
    def scanned_aperture(self) -> Estimate:
        """Algorithm 1: each pixel's extracted value (averaged if extracted more than once)."""
        return make_estimate(self.extracted_mean(), self.extracted_valid(), self._sat_trials.copy())

    def _paper(self, equation) -> Estimate:
        self._require_trials("the paper's equations")
        F = self.measured_floodlit()
        return make_estimate(equation(self.sums(all_trials=False), F.image),
                             self.extracted_valid() & F.valid, self._sat_trials | F.saturated)

    def paper_eq1(self) -> Estimate:
        """The paper's eq. (1) literally: I_trials - F/4, with I_trials = masked sum / N."""
        return self._paper(estimators.paper_eq1)

    def paper_eq2(self) -> Estimate:
        """The paper's eq. (2) literally: (M+1)/(M-1) (M/(M+1) I_trials - F/4)."""
        return self._paper(estimators.paper_eq2)

    def paper_coded(self) -> Estimate:
        """Eq. (1) for non-coaxial views, eq. (2) for coaxial ones, as the paper prescribes."""
        e1, e2 = self.paper_eq1(), self.paper_eq2()
        pick = self.coaxial[:, None, None]
        return Estimate(np.where(pick, e2.image, e1.image), np.where(pick, e2.valid, e1.valid),
                        e1.saturated)

    def normalized(self, *, floodlit: str = "auto") -> Estimate:
        """Normalised coded aperture (estimator 1).

        Non-coaxial views: ``C = E1 - f F``; coaxial: ``C = (E1 - (s kappa + f (1 - s)) F) / (1 - s)``
        with s measured per pixel where a probe exists, else 1/M, and kappa the part of it an
        extracted pixel receives (``coaxial_parts``: 1 without a pattern probe). On-plane ``(1 - f) W``,
        off-plane 0. F is measured or synthesized per ``floodlit``; f is the lit fraction
        realised at each pixel (``realised_fill``) unless the accumulator was given one.
        """
        sums = self.sums(all_trials=False)
        F = self.floodlit(floodlit)
        s, s_valid = self.coaxial_share(floodlit=floodlit)
        kappa, _ = self.coaxial_parts()
        image = estimators.normalized(sums, F.image, share=s, kappa=kappa)
        valid = estimators.valid_pixels(sums, "normalized", seen=self.camera_valid,
                                        floodlit_ok=F.valid & s_valid)
        return make_estimate(image, valid, self._sat_trials | F.saturated | self.probes.saturated)

    def differential(self, *, floodlit: str = "auto") -> Estimate:
        """Differential estimator (estimator 2): ``D = E1 - r E0``; coaxial
        ``(D - s (kappa - r beta) F) / (1 - s)`` (``coaxial_parts``; ``(D - s F) / (1 - s)``
        without a pattern probe), ``r`` the ratio of the fills realised in each pixel's
        extracted and dark trials (``engine.recon.estimators.dark_weight``; 1 with a given fill).

        Non-coaxial views need no floodlit trial. On-plane W, off-plane 0.
        """
        sums = self.sums(all_trials=False)
        saturated = self._sat_trials.copy()
        F = s = kappa = beta = None
        floodlit_ok = True
        if self.coaxial.any():
            flood = self.floodlit(floodlit)
            s, s_valid = self.coaxial_share(floodlit=floodlit)
            kappa, beta = self.coaxial_parts()
            F, floodlit_ok = flood.image, flood.valid & s_valid
            saturated |= self.coaxial[:, None, None] & (flood.saturated | self.probes.saturated)
        image = estimators.differential(sums, floodlit=F, share=s, kappa=kappa, beta=beta)
        valid = estimators.valid_pixels(sums, "differential", seen=self.camera_valid,
                                        floodlit_ok=floodlit_ok)
        return make_estimate(image, valid, saturated)

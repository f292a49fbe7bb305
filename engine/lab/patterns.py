"""Pattern settings as the operator edits them, and the quality figures shown beside them."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from functools import lru_cache

import numpy as np

from engine.errors import SacError
from engine.patterns import PatternSequence, generate, metrics
from engine.patterns.families import ACQUISITION_FAMILIES, REGISTRY

#: One line per acquisition family, from the families table (the GUI's tool tips).
FAMILY_SUMMARIES = {name: REGISTRY[name].summary for name in ACQUISITION_FAMILIES}


@dataclass(frozen=True)
class PatternSettings:
    """What the pattern panel holds; ``build`` turns it into a ``PatternSequence``.

    family : one of ``ACQUISITION_FAMILIES``.
    trials : N (None: the family's own count).
    tile_px, margin_px : tile side and the margin removed on each side for extraction.
    fill : lit fraction per trial (random families).
    seed : pattern seed.
    design_lo_mm, design_hi_mm : the depth range the designed family is designed for, mm
        off the focal plane.
    design : the designed family's options (JSON, from ``design_settings``), "" until designed.
    """

    family: str = "permuted"
    trials: int | None = 8
    tile_px: int = 16
    margin_px: int = 2
    fill: float = 0.5
    seed: int = 0
    design_lo_mm: float = -40.0
    design_hi_mm: float = 40.0
    design: str = ""

    def build(self, shape_rc: tuple[int, int]) -> PatternSequence:
        """The sequence on a reference grid of ``shape_rc`` (``SacError`` for bad settings).

        The last few are kept: the figures are computed when the operator edits the settings
        and the same sequence then drives the acquisition (a large design takes a while).
        """
        return _build(self, tuple(int(n) for n in shape_rc))

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> "PatternSettings":
        """Settings from a (possibly stale) saved dict; unknown or malformed fields fall back."""
        base = PatternSettings()
        if not isinstance(data, dict):
            return base
        changes = {}
        for name, default in asdict(base).items():
            if name not in data:
                continue
            value = data[name]
            try:
                if name in ("family", "design"):
                    value = str(value)
                elif name in ("fill", "design_lo_mm", "design_hi_mm"):
                    value = float(value)
                elif name == "trials" and value is None:
                    pass
                else:
                    value = int(value)
            except (TypeError, ValueError):
                continue
            changes[name] = value
        return replace(base, **changes)


@lru_cache(maxsize=4)
def _build(settings: PatternSettings, shape_rc: tuple[int, int]) -> PatternSequence:
    return _generate(settings, shape_rc)


def _generate(settings: PatternSettings, shape_rc: tuple[int, int]) -> PatternSequence:
    if settings.family not in ACQUISITION_FAMILIES:
        raise SacError(f"pattern family {settings.family!r} cannot drive an acquisition "
                       f"(expected one of {', '.join(ACQUISITION_FAMILIES)})")
    options = {}
    if settings.family == "designed":
        if not settings.design:
            raise SacError("the designed family is made for the rig's calibration: it is "
                           "designed when the bench is open (design_settings)")
        options = json.loads(settings.design)
    return generate(settings.family, shape_rc=shape_rc, trials=settings.trials, tile_px=settings.tile_px,
                    margin_px=settings.margin_px, fill=settings.fill, seed=settings.seed, **options)


def design_settings(settings: PatternSettings, calibration, *, camera: int | None = None
                    ) -> PatternSettings:
    """``settings`` of the designed family with their design for ``calibration`` over
    ``design_lo_mm..design_hi_mm`` (``engine.patterns.designer``), its prediction recorded
    with it: the predicted residual's mean and sd at the range's ends and middle for the
    central camera (``camera``), beside pseudo-random's with the same trials. A second or so:
    a worker."""
    from engine.patterns.designer import design_for_rig, predicted_residual

    if settings.family != "designed":
        return settings
    if calibration is None:
        raise SacError("no calibration yet: open the bench first (the design is the rig's)")
    if not settings.trials:
        raise SacError("the designed family needs a trial budget")
    design = design_for_rig(calibration, depth_range_mm=(settings.design_lo_mm, settings.design_hi_mm),
                            trials=int(settings.trials), tile_px=settings.tile_px)
    options = dict(design.options)
    seq = generate("designed", shape_rc=calibration.ref_shape_rc, trials=settings.trials,
                   tile_px=settings.tile_px, margin_px=settings.margin_px, seed=settings.seed, **options)
    rival = generate("pseudo-random", shape_rc=calibration.ref_shape_rc, trials=settings.trials,
                     tile_px=settings.tile_px, margin_px=settings.margin_px, seed=settings.seed)
    cam = calibration.central_camera() if camera is None else int(camera)
    lo, hi = design.depth_range_mm
    sds = [[float(np.nanstd(predicted_residual(s, calibration, d, camera=cam))) for d in (lo, hi)]
           for s in (seq, rival)]
    options["design"] = {**options["design"], "exact_trials": design.exact_trials,
                         "camera": cam, "predicted_sd": max(sds[0]), "pseudo_random_sd": max(sds[1])}
    return replace(settings, design=json.dumps(options))


def pattern_summary(sequence: PatternSequence, *, below_k: int = 4) -> dict:
    """The quality figures of ``sequence`` (``engine.patterns.metrics``), JSON-ready; a
    designed sequence's prediction first."""
    design = sequence.params.get("design") if sequence.family == "designed" else None
    predicted = {} if not isinstance(design, dict) else {
        "design_share": design.get("same_colour_share"),
        "design_sd": design.get("predicted_sd"), "design_rival_sd": design.get("pseudo_random_sd"),
        "design_exact_trials": design.get("exact_trials")}
    return {**{k: v for k, v in predicted.items() if v is not None},
            **metrics(sequence).summary(below_k=below_k)}


# name -> (label, what it measures and why it matters, out-of-range test on (value, settings))
METRICS = {
    "design_share": ("predicted same-colour share", "designed: share of the off-plane rays over "
                     "the depth range that land on a tile of the extracted tile's colour; each "
                     "adds to the residual (0: none from the pattern; docs/patterns.md).",
                     lambda v, s: v > 0.1),
    "design_sd": ("predicted off-plane residual sd", "designed: sd of C / ((1 - f) F) an "
                  "unoccluded plane at the range's ends leaves (the larger), central camera.",
                  None),
    "design_rival_sd": ("same, pseudo-random", "the same prediction for pseudo-random tiles "
                        "with the same trials.", None),
    "design_exact_trials": ("trials for zero residual", "designed: the fewest trials whose "
                            "colouring leaves no same-colour collision over the range.", None),
    "trials": ("trials", "N, coded trials in the sequence (the floodlit step comes on top).",
               None),
    "pixel_count_min": ("least extractions per pixel",
                        "n1 of the pixel extracted least often; 0 leaves a hole in every "
                        "confocal image (paper 4.1 property 1).", lambda v, s: v < 1),
    "pixel_count_mean": ("mean extractions per pixel", "n1 averaged over the extractable "
                         "pixels: the estimate's noise falls as 1/sqrt(n1).", None),
    "pixel_count_max": ("most extractions per pixel", "n1 of the pixel extracted most often.",
                        None),
    "fill_mean": ("mean lit fraction", "f, lit share of the projector per trial; the paper "
                  "uses 1/2 (the normalized estimator's coefficient).",
                  lambda v, s: abs(v - s.fill) > 0.1),
    "fill_min": ("least lit fraction", "the emptiest trial's lit share (paper 4.1 property "
                 "3: every trial equally full).", lambda v, s: v < 0.5 * s.fill),
    "fill_max": ("most lit fraction", "the fullest trial's lit share.",
                 lambda v, s: v > min(1.0, 1.5 * s.fill)),
    "duty_factor": ("duty factor", "p, share extracted per trial (tile interiors); the paper "
                    "sees p about 0.4 at f = 1/2.", lambda v, s: v <= 0),
    "tile_corr_mean": ("mean tile correlation", "mean |r| between tiles over the trials; "
                       "tiles must be lit independently (paper 4.1 property 2).",
                       lambda v, s: v > 0.3),
    "tile_corr_max": ("largest tile correlation", "largest |r| between two tiles; near 1 two "
                      "tiles are always lit together and their light cannot be told apart.",
                      lambda v, s: v > 0.9),
    "tiles": ("tiles", "tiles on the reference grid.", None),
    "tile_count_min": ("least trials lit per tile", "a tile lit in no trial is never seen "
                       "confocally.", lambda v, s: v < 1),
    "tile_count_mean": ("mean trials lit per tile", "about N f.", None),
    "tile_count_max": ("most trials lit per tile", "the tile lit most often (property 1: "
                       "every tile lit equally often).", None),
}


def metric_rows(summary: dict, settings: PatternSettings) -> list[tuple[str, str, bool, str]]:
    """The figures as table rows ``(label, value, out_of_range, tooltip)``, in summary order.

    Counts "below k" (pixels or tiles extracted in fewer than k trials) are out of range when
    any is; unknown keys are shown as they are.
    """
    rows = []
    for key, value in summary.items():
        label, tip, bad = METRICS.get(key, (key.replace("_", " "), "", None))
        if key.startswith(("pixels_below_", "tiles_below_")):
            k = key.rsplit("_", 1)[1]
            what = key.split("_", 1)[0]
            label = f"{what} in fewer than {k} trials"
            tip = (f"{what} extracted fewer than {k} times: their confocal estimate rests on "
                   f"few samples and is noisy (more trials, or a design that lights each "
                   f"tile equally often).")
            bad = lambda v, s: v > 0  # noqa: E731
        text = f"{value:.3g}" if isinstance(value, float) else str(value)
        out = bool(bad(value, settings)) if bad is not None and value == value else False
        rows.append((label, text, out, tip))
    return rows

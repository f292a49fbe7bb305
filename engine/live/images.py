"""The images live mode shows, straight from a window's rectified sums, in float32.

The estimators are ``engine.recon.estimators`` (design note estimators 1 and 2, the ones the
accumulator uses) with the floodlit synthesised from the window's own trials (``Sa / (N f)``,
so it moves with the scene) and the coaxial share ``s = 1/M`` (live mode has no probe trial);
they run in float32 on exactly what is shown, which makes an image several times cheaper than
through ``ConfocalAccumulator`` (tests/live check that both agree).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import SacError
from engine.recon import estimators
from engine.recon.estimate import Estimate

ESTIMATORS = ("differential", "normalized")


@dataclass(frozen=True)
class LiveImages:
    """confocal : (rows, cols) one camera's confocal image; confocal_sap : (rows, cols) every
    camera's confocal image combined; sap : (rows, cols) the synthesised floodlit views combined
    (the window's SAP); views : (V, rows, cols) the per-camera confocal images; trials : trials
    in the window."""

    confocal: Estimate
    confocal_sap: Estimate
    sap: Estimate | None
    views: Estimate
    trials: int


def _mean_over_views(image: np.ndarray, valid: np.ndarray) -> Estimate:
    """The views' mean of ``image`` (V, rows, cols), which is 0 wherever not ``valid``."""
    # a bool is one byte: summed as uint8 (exact below 256 views), then the int64 count the
    # division always had
    small = valid.shape[0] < 256
    count = (np.add.reduce(valid.view(np.uint8), axis=0, dtype=np.uint8).astype(np.int64)
             if small else valid.sum(axis=0))
    total = image.sum(axis=0, dtype=np.float32)
    combined = np.divide(total, count, out=np.zeros_like(total), where=count > 0)
    return Estimate(combined, count > 0, np.zeros(count.shape, bool))


def live_images(live, *, estimator: str = "differential", camera: int | None = None,
                sap: bool = True) -> LiveImages:
    """Rectify the live window's sums now and make the shown images.

    live : a :class:`~engine.live.window.LiveAccumulator`; estimator : "differential"
    (``E1 - E0``) or "normalized" (``E1 - f F``, f realised per pixel), coaxial views corrected with ``s = 1/M``.
    sap : False skips the floodlit SAP (``sap`` is then None): a display that shows only the
    confocal image saves its passes.
    """
    r = live.rectified(sa_views=sa_views_needed(live, estimator=estimator, sap=sap))
    return images_from_rectified(r, live, estimator=estimator, camera=camera, sap=sap)


def sa_views_needed(live, *, estimator: str, sap: bool):
    """The views whose all-trials sum an image needs: all for the normalised estimator or the
    SAP, else only the coaxial views (the differential estimator's coaxial correction)."""
    if estimator == "normalized" or sap:
        return None
    return set(np.flatnonzero(live.coaxial).tolist())


def images_from_rectified(r: dict, live, *, estimator: str = "differential",
                          camera: int | None = None, sap: bool = True) -> LiveImages:
    """:func:`live_images` from an already rectified window ``r`` (``live.rectified()``, its
    counts copied): the part that reads no live state, so it may run beside new trials."""
    if estimator not in ESTIMATORS:
        raise SacError(f"live estimator {estimator!r} must be one of {', '.join(ESTIMATORS)}")
    sums = live.estimator_sums(r)
    ok = r["valid"] & ~r["saturated"]
    F = estimators.synthesized_floodlit(sums)   # 0 in views whose Sa was not asked for
    s = estimators.nominal_share(sums, dtype=np.float32)
    if estimator == "differential":
        image = estimators.differential(sums, floodlit=F, share=s, dtype=np.float32)
    else:
        image = estimators.normalized(sums, F, share=s, dtype=np.float32)
    valid = estimators.valid_pixels(sums, estimator, seen=ok)
    image = image.astype(np.float32, copy=False)   # the estimator's own new array
    np.copyto(image, np.float32(0), where=~valid)
    views = Estimate(image, valid, r["saturated"])
    camera = live.plan.calibration.central_camera() if camera is None else camera
    one = Estimate(image[camera], valid[camera], r["saturated"][camera])
    combined = _mean_over_views(image, valid)
    combined = Estimate(combined.image, combined.valid, r["saturated"].any(axis=0))
    sap_image = _mean_over_views(np.where(ok, F, np.float32(0)), ok) if sap else None
    return LiveImages(one, combined, sap_image, views, sums.trials)

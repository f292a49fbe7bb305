"""The images live mode shows, from a :class:`~engine.live.window.LiveAccumulator`."""

from __future__ import annotations

from dataclasses import dataclass

from engine.pipeline.products import estimator_views
from engine.recon.estimate import Estimate
from engine.recon.sap import confocal_sap, synthetic_aperture


@dataclass(frozen=True)
class LiveImages:
    """confocal : (rows, cols) one camera's confocal image; confocal_sap : (rows, cols) every
    camera's confocal image combined; sap : (rows, cols) the synthesised floodlit views combined
    (the window's SAP); trials : trials in the window."""

    confocal: Estimate
    confocal_sap: Estimate
    sap: Estimate
    trials: int


def live_images(live, *, estimator: str = "differential", camera: int | None = None) -> LiveImages:
    """Rectify the live sums now and make the shown images (estimator as in
    :func:`engine.pipeline.products.estimator_views`; the floodlit is synthesised from the
    window's own trials, so it moves with the scene)."""
    acc = live.accumulator()
    camera = live.plan.calibration.central_camera() if camera is None else camera
    views = estimator_views(acc, estimator) if estimator != "normalized" \
        else acc.normalized(floodlit="synthesized")
    floodlit = acc.synthesized_floodlit()
    one = Estimate(views.image[camera], views.valid[camera], views.saturated[camera])
    return LiveImages(one, confocal_sap(views), synthetic_aperture(floodlit.image, valid=floodlit.valid),
                      acc.trial_count)

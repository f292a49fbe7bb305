"""What a confocal acquisition produces, computed from its listener: the images the demo
writes, the GUI shows and a session reconstructs to."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.projection.compose import compose_projector_frame
from engine.recon.estimate import Estimate
from engine.recon.matte import holdout_matte, inverse_matte
from engine.recon.sap import combine_views, confocal_sap
from engine.recon.separation import separate_direct_global

ESTIMATORS = ("normalized", "differential", "paper_eq", "scanned")


def estimator_views(accumulator, name: str) -> Estimate:
    """Per-camera confocal images (V, rows, cols) by one estimator.

    normalized: the note's estimator 1 (paper eq. (1)/(2), normalised); differential: E1 - E0
    (coaxially corrected); paper_eq: eqs. (1)/(2) literally; scanned: algorithm 1 (a scan
    sequence's extracted values).
    """
    if name == "normalized":
        return accumulator.normalized()
    if name == "differential":
        return accumulator.differential()
    if name == "paper_eq":
        return accumulator.paper_coded()
    if name == "scanned":
        return accumulator.scanned_aperture()
    raise SacError(f"unknown estimator {name!r} (expected one of {', '.join(ESTIMATORS)})")


@dataclass(frozen=True)
class Products:
    """The images of one acquisition (all in reference coordinates).

    floodlit : (V, rows, cols) measured (or synthesised) floodlit views.
    sap : (rows, cols) synthetic aperture photograph (floodlit views combined).
    confocal : per estimator name, (V, rows, cols).
    confocal_sap : (rows, cols) per-camera confocal images combined (the chosen estimator).
    direct, global_ : (V, rows, cols) direct/global separation.
    camera : index of the reference camera used for single-view images.
    estimator : the estimator of ``confocal_sap``.
    focal_plane : the plane the trials were composed for and every image shows (the plan's).
    """

    floodlit: Estimate
    sap: Estimate
    confocal: dict
    confocal_sap: Estimate
    direct: Estimate
    global_: Estimate
    camera: int
    estimator: str
    focal_plane: FocalPlane = FocalPlane()


def make_products(listener, *, estimator: str = "normalized", sap_method: str = "mean",
                  estimators=("normalized", "differential", "paper_eq")) -> Products:
    """Every product of the trials a ``ConfocalListener`` has seen so far."""
    acc = listener.accumulator
    if acc.trial_count == 0:
        raise SacError("no trials acquired yet: nothing to reconstruct")
    calibration = listener.calibration
    floodlit = acc.floodlit()
    # the views were sampled once, at the acquisition's focal plane: combine them as they are
    sap = combine_views(floodlit.image, valid=floodlit.valid, method=sap_method)
    names = tuple(dict.fromkeys((*estimators, estimator)))
    confocal = {name: estimator_views(acc, name) for name in names}
    combined = confocal_sap(confocal[estimator], method=sap_method)
    separation = separate_direct_global(acc)
    return Products(floodlit, sap, confocal, combined, separation.direct, separation.global_,
                    calibration.central_camera(), estimator, listener.focal_plane)


def filled(estimate: Estimate, *, radius_px: float = 2.0) -> np.ndarray:
    """The image with invalid pixels filled from valid neighbours (normalised convolution).

    For showing and for mattes only: tiled patterns with margins never extract the margin
    pixels, which would otherwise print the tile grid into every image and matte. Pixels with
    no valid neighbour within a few radii stay 0. Raw values and validity stay in the Estimate.
    """
    image = np.where(estimate.valid, estimate.image, 0.0).astype(np.float32)
    weight = estimate.valid.astype(np.float32)
    if image.ndim == 3:
        return np.stack([filled(Estimate(i, v, s), radius_px=radius_px)
                         for i, v, s in zip(estimate.image, estimate.valid, estimate.saturated)])
    import cv2
    num = cv2.GaussianBlur(image, (0, 0), radius_px)
    den = cv2.GaussianBlur(weight, (0, 0), radius_px)
    out = np.where(den > 1e-3, num / np.maximum(den, 1e-6), 0.0)
    return np.where(estimate.valid, image, out).astype(np.float32)


def single_view(estimate: Estimate, camera: int) -> Estimate:
    return Estimate(estimate.image[camera], estimate.valid[camera], estimate.saturated[camera])


def view_matte(products: Products, *, lo: float, hi: float | None = None, inverse: bool = False,
               camera: int | None = None) -> np.ndarray:
    """Holdout matte (or its inverse) of one camera's confocal image over its floodlit view.

    Returns float32 (rows, cols) alpha in [0, 1]."""
    camera = products.camera if camera is None else camera
    confocal = single_view(products.confocal[products.estimator], camera)
    floodlit = single_view(products.floodlit, camera)
    # Fill never-extracted margin pixels first, so the matte carries no tile grid.
    confocal = Estimate(filled(confocal), floodlit.valid, confocal.saturated)
    alpha = holdout_matte(confocal, floodlit, lo=lo, hi=hi)
    return inverse_matte(alpha) if inverse else alpha


# The confocal / floodlit ratios at and below which the holdout matte is 0, at and above which
# it is 1 (sac reconstruct's --matte-lo / --matte-hi defaults; sac reprocess uses them).
MATTE_LO, MATTE_HI = 0.1, 0.3


def result_mattes(products: Products, *, lo: float = MATTE_LO, hi: float = MATTE_HI) -> dict:
    """The holdout matte and its inverse, labelled as a result folder names them."""
    return {"holdout matte": view_matte(products, lo=lo, hi=hi),
            "inverse matte": view_matte(products, lo=lo, hi=hi, inverse=True)}


def linear_light_codes(image: np.ndarray, calibration: Calibration) -> np.ndarray:
    """Code fractions (0..1) that make the projector emit ``image`` as relative light.

    With a measured projector response (``calibration.radiometry["projector"]``) grey levels
    are pre-distorted through its inverse, so mattes and grey patterns are linear in light;
    binary images and linear projectors pass unchanged (0 and 1 are fixed points).
    """
    from engine.calib.radiometric import predistort, projector_response_of

    image = np.clip(np.asarray(image, np.float32), 0.0, 1.0)
    response = projector_response_of(calibration, 0)
    if response is None or np.all((image == 0) | (image == 1)):
        return image
    return predistort(image, response, dtype="uint16").astype(np.float32) / 65535.0


def matte_frame(alpha: np.ndarray, calibration: Calibration, *,
                focal_plane: FocalPlane = FocalPlane()) -> np.ndarray:
    """The projector frame that lights the scene through a matte (paper figure 10) on the
    focal plane ``focal_plane`` (the products' own: ``Products.focal_plane``), linear in light
    when the projector's response is calibrated."""
    return compose_projector_frame(linear_light_codes(alpha, calibration),
                                   calibration.at_plane(focal_plane), sampling="linear")

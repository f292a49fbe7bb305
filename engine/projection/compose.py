"""Warp one reference-plane image into every virtual projector; coalesce into physical frames.

The paper's step "we coalesce 16 copies of this pattern to form a single 1024 x 768 pixel
image": each virtual projector ``k`` owns ``region_rc`` of physical projector
``physical_index`` and sees the reference plane through ``region_from_ref``. Each region is
warped straight into a view of the output frame (a region-sized ``cv2.warpPerspective`` with
``dst=`` that view and a black border), so composing costs little more than the bare warps;
what no region covers stays black.

Composition takes homographies, never a depth: the calibration given holds the devices'
homographies of the focal plane to light. For a plane other than the reference plane the
caller passes ``calibration.at_plane(focal_plane)`` (``engine.pipeline.frames.PlanFrames``
does), the one mechanism that moves the devices to a plane (design note), so that every
projector's copy of the pattern converges on it.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError
from engine.geometry.homography import apply_homography

SAMPLINGS = ("nearest", "linear", "area")


def _check_image(ref_image, calibration: Calibration) -> np.ndarray:
    img = np.asarray(ref_image)
    if img.shape != tuple(calibration.ref_shape_rc):
        raise SacError(f"reference image has shape {img.shape}, expected the calibration's "
                       f"reference grid {tuple(calibration.ref_shape_rc)}")
    if img.dtype != bool and not np.issubdtype(img.dtype, np.floating):
        raise SacError(f"reference image must be bool or float in [0, 1], got dtype {img.dtype}")
    return img


def _source(img: np.ndarray, dtype: np.dtype, max_value: int) -> tuple[np.ndarray, bool]:
    """The reference image in the projector's dtype, 0..1 -> 0..max_value, and whether it is
    binary there (only 0 and max_value)."""
    if img.dtype == bool:
        return np.ascontiguousarray(img).view(np.uint8) * dtype.type(max_value), True
    img = np.ascontiguousarray(img, np.float32)
    # min and max propagate NaN, which fails both comparisons; inf fails one (and this is
    # 5x faster than cv2.checkRange).
    if not (img.min() >= 0.0 and img.max() <= 1.0):
        raise SacError("reference image values must lie in [0, 1]")
    if dtype == np.uint8:
        src = cv2.convertScaleAbs(img, alpha=float(max_value))  # rounds and saturates
    else:
        src = (img * np.float32(max_value) + np.float32(0.5)).astype(dtype)
    between = cv2.countNonZero(cv2.inRange(src, 1, max_value - 1))
    return src, between == 0


def _check_device(device: VirtualDevice, calibration: Calibration) -> None:
    fmt = calibration.projector_format
    row0, col0, rows, cols = device.region_rc
    if not 0 <= device.physical_index < fmt.count:
        raise SacError(f"projector {device.name!r}: physical_index {device.physical_index} is "
                       f"outside 0..{fmt.count - 1}")
    if rows <= 0 or cols <= 0 or row0 < 0 or col0 < 0 or row0 + rows > fmt.shape_rc[0] \
            or col0 + cols > fmt.shape_rc[1]:
        raise SacError(f"projector {device.name!r}: region_rc {tuple(device.region_rc)} is not "
                       f"inside its {fmt.shape_rc[0]}x{fmt.shape_rc[1]} frame")


def _area_prefilter(src: np.ndarray, H: np.ndarray, region_rc) -> tuple[np.ndarray, np.ndarray]:
    """Box-filter ``src`` down to about the region's sampling rate (cv2.INTER_AREA) and return
    it with the homography from the reduced image, so a linear warp then averages every
    reference pixel a projector pixel covers instead of skipping some."""
    rows, cols = region_rc[2:]
    centre = np.array([(cols - 1) / 2.0, (rows - 1) / 2.0])
    Hinv = np.linalg.inv(H)
    around = centre + np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    ref = apply_homography(Hinv, around)
    # Reference pixels per projector pixel: sqrt of the local |Jacobian| of ref <- region.
    scale = float(np.sqrt(abs(np.linalg.det(np.stack([ref[1] - ref[0], ref[2] - ref[0]])))))
    if scale <= 1.0:
        return src, H
    small = cv2.resize(src, None, fx=1.0 / scale, fy=1.0 / scale, interpolation=cv2.INTER_AREA)
    sx, sy = src.shape[1] / small.shape[1], src.shape[0] / small.shape[0]
    # cv2.resize puts reduced pixel u's centre at (u + 0.5) * s - 0.5 in the source.
    ref_from_small = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5],
                               [0.0, 0.0, 1.0]])
    return small, H @ ref_from_small


def _warp(src: np.ndarray, H: np.ndarray, region_rc, sampling: str, dst: np.ndarray) -> np.ndarray:
    if sampling == "area":
        src, H = _area_prefilter(src, H, region_rc)
    flags = cv2.INTER_NEAREST if sampling == "nearest" else cv2.INTER_LINEAR
    # A region-sized warp with a black constant border writes every pixel of the region
    # (black beyond the footprint); it measured ~10% faster than BORDER_TRANSPARENT.
    return cv2.warpPerspective(src, H, (region_rc[3], region_rc[2]), dst=dst, flags=flags,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def _sampling(binary: bool, sampling: str | None) -> str:
    if sampling is None:
        return "nearest" if binary else "linear"
    if sampling not in SAMPLINGS:
        raise SacError(f"sampling {sampling!r} is not one of {', '.join(SAMPLINGS)}")
    return sampling


def _plan(calibration: Calibration) -> list:
    """Checked devices of the calibration with their frame slices and region homographies."""
    plan = []
    for device in calibration.projectors:
        _check_device(device, calibration)
        row0, col0, rows, cols = device.region_rc
        plan.append((device.physical_index, slice(row0, row0 + rows), slice(col0, col0 + cols),
                     device.region_from_ref(), device.region_rc))
    return plan


def compose_projector_frame(ref_image: np.ndarray, calibration: Calibration, *,
                            sampling: str | None = None,
                            out: np.ndarray | None = None) -> np.ndarray:
    """The physical projector frame(s) that light ``ref_image`` on the focal plane.

    Parameters
    ----------
    ref_image : bool or float (rows, cols) on the reference grid, values in [0, 1] (a
        pattern's lit mask, a matte, flood = all ones).
    calibration : the devices' homographies of the plane to light (the rig's calibration for
        the reference plane, ``calibration.at_plane(focal_plane)`` for another), regions and
        projector format.
    sampling : "nearest" (default for binary images: the frame stays binary), "linear"
        (default for mattes) or "area" (box-averages reference pixels when a projector pixel
        covers several).
    out : optional preallocated frame of ``projector_format.array_shape`` to fill.

    Returns
    -------
    frame : (count, rows, cols) [or (..., channels)] in ``projector_format.dtype``;
        0..1 maps to 0..max of the dtype, outside every region 0.
    """
    img = _check_image(ref_image, calibration)
    fmt = calibration.projector_format
    dtype = np.dtype(fmt.dtype)
    plan = _plan(calibration)
    src, binary = _source(img, dtype, fmt.max_value)
    sampling = _sampling(binary, sampling)
    if fmt.channels > 1:
        src = np.ascontiguousarray(np.repeat(src[..., None], fmt.channels, axis=2))
    if out is None:
        frame = np.zeros(fmt.array_shape, dtype)
    else:
        if out.shape != fmt.array_shape or out.dtype != dtype:
            raise SacError(f"out has shape {out.shape} {out.dtype}, expected "
                           f"{fmt.array_shape} {dtype}")
        frame = out
        frame[...] = 0
    # Regions are disjoint on a mirror rig; if two overlap, the later device's region
    # overwrites the earlier.
    for physical, rows, cols, H, region_rc in plan:
        _warp(src, H, region_rc, sampling, frame[physical, rows, cols])
    return frame


def warp_to_region(ref_image: np.ndarray, calibration: Calibration, device: VirtualDevice, *,
                   sampling: str | None = None) -> np.ndarray:
    """One virtual projector's copy of ``ref_image``: (rows, cols) of its region, in the
    projector dtype (the same pixels ``compose_projector_frame`` writes there); ``device`` is
    one of ``calibration.projectors`` (its homography is the plane's)."""
    img = _check_image(ref_image, calibration)
    _check_device(device, calibration)
    dtype = np.dtype(calibration.projector_format.dtype)
    src, binary = _source(img, dtype, calibration.projector_format.max_value)
    region = np.zeros(device.region_rc[2:], dtype)
    return _warp(src, device.region_from_ref(), device.region_rc, _sampling(binary, sampling), region)


def region_masks(calibration: Calibration) -> list[np.ndarray]:
    """bool (rows, cols) per virtual projector: the pixels of its region that reach the
    reference grid (its footprint) through the calibration's homographies, in projector order."""
    flood = np.ones(calibration.ref_shape_rc, bool)
    return [warp_to_region(flood, calibration, d) > 0
            for d in calibration.projectors]

"""Rectification: physical camera frames -> virtual camera views in reference coordinates.

Each virtual camera owns a region of one physical camera frame. Its calibrated homography
``region_from_ref`` maps reference pixels into that region, so one ``cv2.warpPerspective`` with
``WARP_INVERSE_MAP`` samples the region at every reference pixel: no matrix inversion at run
time, and mirrored devices (negative determinant) need nothing special.

Everything that does not depend on the frame (matrices, regions, validity masks) is computed
once in a :class:`RectifyPlan`, so a trial costs only the warps.

Another focal plane is rectified the same way, from the camera frame, through the plane's
homographies (``plan_rectification(calibration.at_plane(focal_plane))``): every view is sampled
once, never shifted after rectification.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.homography import apply_homography

Linearize = Callable[[np.ndarray], np.ndarray]

_WARP_FLAGS = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP


@dataclass(frozen=True)
class RectifyPlan:
    """What rectification needs, precomputed from a calibration.

    Attributes
    ----------
    ref_shape_rc : (rows, cols) of the reference grid.
    frame_shape : shape of the physical camera frame array, (count, rows, cols).
    physical_index : (V,) int, which physical frame each virtual camera lives in.
    regions_rc : V tuples (row0, col0, rows, cols).
    region_from_ref : (V, 3, 3) float64, reference pixels -> region-local pixels.
    valid : (V, rows, cols) bool, reference pixels whose sample lies inside the camera's region
        (None from ``plan_rectification(..., validity=False)``).
    saturation_level : raw value at or above which a camera pixel counts as saturated.
    names : V camera names (for error messages).
    """

    ref_shape_rc: tuple[int, int]
    frame_shape: tuple[int, ...]
    physical_index: np.ndarray
    regions_rc: tuple[tuple[int, int, int, int], ...]
    region_from_ref: np.ndarray
    valid: np.ndarray
    saturation_level: float
    names: tuple[str, ...]

    @property
    def view_count(self) -> int:
        return len(self.regions_rc)

    @property
    def views_shape(self) -> tuple[int, int, int]:
        return (self.view_count, *self.ref_shape_rc)


def valid_spans(region_from_ref: np.ndarray, region_rc, ref_shape_rc) -> tuple[np.ndarray, np.ndarray]:
    """Per reference row, the columns ``first..last`` (inclusive) that a camera's region sees.

    A projective map keeps lines straight, and on one reference row each condition (sample
    column within ``0..cols-1``, sample row within ``0..rows-1``, in front of the device) is a
    linear inequality in the column once multiplied by the positive homogeneous coordinate: the
    valid columns of a row are one interval, found from the homography's entries per row
    (O(rows)), not by mapping every grid cell. ``region_from_ref`` may be a (V, 3, 3) stack
    with ``region_rc`` (V, 4): then ``first, last`` are (V, rows).

    Returns
    -------
    (first, last) : (rows,) int64 each; a row with ``first > last`` sees nothing.
    """
    rows, cols = (int(v) for v in ref_shape_rc)
    H = np.asarray(region_from_ref, float)
    single = H.ndim == 2
    H = H.reshape(-1, 3, 3)
    regions = np.asarray(region_rc, float).reshape(-1, 4)
    # the overall sign of a homography is arbitrary: "in front" is the sign at the centre
    sign = np.sign(H[:, 2, 0] * (cols - 1) / 2 + H[:, 2, 1] * (rows - 1) / 2 + H[:, 2, 2])
    H = H * np.where(sign == 0, 1.0, sign)[:, None, None]
    x_max, y_max = (regions[:, 3] - 1)[:, None], (regions[:, 2] - 1)[:, None]
    # x' = H00 c + (H01 r + H02), the same for y' and w; each condition is p c + q(r) >= 0:
    # w > 0, x' >= 0, x_max w - x' >= 0, y' >= 0, y_max w - y' >= 0   -> A (V, 5, 3)
    A = np.stack([H[:, 2], H[:, 0], x_max * H[:, 2] - H[:, 0], H[:, 1], y_max * H[:, 2] - H[:, 1]], axis=1)
    p = A[:, :, 0:1]
    q = A[:, :, 1:2] * np.arange(rows, dtype=float) + A[:, :, 2:3]  # (V, 5, rows)
    bound = -q / np.where(p == 0, 1.0, p)
    bound[:, 0] += np.where(p[:, 0] > 0, 1e-12, -1e-12)  # w > 0 strictly
    lo = np.max(np.where(p > 0, bound, -np.inf), axis=1)
    hi = np.min(np.where(p < 0, bound, np.inf), axis=1)
    # a condition that does not depend on the column holds on the whole row or nowhere
    fails = np.concatenate([q[:, :1] <= 0, q[:, 1:] < 0], axis=1)
    lo = np.where(np.any((p == 0) & fails, axis=1), np.inf, lo)
    # a sample within 1e-9 px of the region's edge is inside (the bilinear taps are)
    first = np.maximum(np.ceil(np.clip(lo, -1.0, cols) - 1e-9), 0).astype(np.int64)
    last = np.minimum(np.floor(np.clip(hi, -1.0, cols) + 1e-9), cols - 1).astype(np.int64)
    return (first[0], last[0]) if single else (first, last)


def spans_mask(first: np.ndarray, last: np.ndarray, cols: int) -> np.ndarray:
    """(rows, cols) bool of per-row inclusive column spans."""
    # int16 holds every column (MAX_SIDE_PX 16384) and halves the memory traffic of int64
    c = np.arange(cols, dtype=np.int16)
    return (c >= first.astype(np.int16)[:, None]) & (c <= last.astype(np.int16)[:, None])


def region_validity(region_from_ref: np.ndarray, region_rc, ref_shape_rc) -> np.ndarray:
    """Reference pixels that a camera's region actually sees.

    Parameters
    ----------
    region_from_ref : (3, 3) homography, reference pixels -> region-local pixels.
    region_rc : (row0, col0, rows, cols) of the region.
    ref_shape_rc : (rows, cols) of the reference grid.

    Returns
    -------
    (rows, cols) bool: True where the sample point lies inside the region (bilinear support
    included) and in front of the device (positive homogeneous coordinate); built from the
    per-row spans of :func:`valid_spans`.
    """
    first, last = valid_spans(region_from_ref, region_rc, ref_shape_rc)
    return spans_mask(first, last, int(ref_shape_rc[1]))


def plan_rectification(calibration: Calibration, *, validity: bool = True) -> RectifyPlan:
    """Precompute the per-camera warps of ``calibration``.

    ``validity=False`` leaves ``valid`` None, for a caller that takes each view's validity
    from its homography as it goes (``valid_spans``) instead of holding V masks.

    Raises
    ------
    SacError if a camera's region lies outside its physical frame or names a missing frame.
    """
    fmt = calibration.camera_format
    frame_shape = fmt.array_shape
    if fmt.channels != 1:
        raise SacError(f"camera_format.channels={fmt.channels}: rectification expects grey "
                       "frames (channels 1)")
    if not calibration.cameras:
        raise SacError("calibration has no cameras to rectify")
    mats, regions, indices, masks = [], [], [], []
    for cam in calibration.cameras:
        row0, col0, rows, cols = (int(v) for v in cam.region_rc)
        if not 0 <= cam.physical_index < fmt.count:
            raise SacError(f"camera {cam.name!r}: physical_index {cam.physical_index} is not "
                           f"one of the {fmt.count} physical cameras")
        if row0 < 0 or col0 < 0 or rows < 2 or cols < 2 or row0 + rows > fmt.shape_rc[0] \
                or col0 + cols > fmt.shape_rc[1]:
            raise SacError(f"camera {cam.name!r}: region_rc {tuple(cam.region_rc)} does not fit "
                           f"in the {fmt.shape_rc[0]}x{fmt.shape_rc[1]} camera frame")
        H = cam.region_from_ref()
        mats.append(H)
        regions.append((row0, col0, rows, cols))
        indices.append(cam.physical_index)
        if validity:
            masks.append(region_validity(H, (row0, col0, rows, cols), calibration.ref_shape_rc))
    return RectifyPlan(ref_shape_rc=tuple(calibration.ref_shape_rc), frame_shape=frame_shape,
                       physical_index=np.array(indices, int), regions_rc=tuple(regions),
                       region_from_ref=np.array(mats), valid=np.array(masks) if validity else None,
                       # the sensor's white level when the format knows it (12-bit in uint16)
                       saturation_level=float(getattr(fmt, "saturation_level", fmt.max_value)),
                       names=tuple(c.name for c in calibration.cameras))


def check_frames(frames: np.ndarray, plan: RectifyPlan, what: str) -> np.ndarray:
    """``frames`` as an array, or SacError naming ``what`` if its shape is not the plan's."""
    frames = np.asarray(frames)
    if frames.shape != plan.frame_shape:
        raise SacError(f"{what}: camera frame array has shape {frames.shape}, expected "
                       f"{plan.frame_shape} (count, rows, cols) from the calibration")
    return frames


def rectify(frames: np.ndarray, plan: RectifyPlan, *, linearize: Linearize | None = None,
            out: np.ndarray | None = None, what: str = "frame") -> np.ndarray:
    """Warp every virtual camera's region of ``frames`` into reference coordinates.

    Parameters
    ----------
    frames : (count, rows, cols) uint8 or uint16 (or float), the physical camera frames.
    plan : from :func:`plan_rectification`.
    linearize : optional callable ``frames -> float array of the same shape`` applied before
        warping (the radiometric calibration's inverse response).
    out : optional (V, ref_rows, ref_cols) float32 array to write into (no allocation).
    what : name of the frame for error messages (e.g. ``"trial 3"``).

    Returns
    -------
    (V, ref_rows, ref_cols) float32. Pixels outside a camera's region hold the nearest border
    sample; ``plan.valid`` says which pixels are real.
    """
    frames = check_frames(frames, plan, what)
    if linearize is not None:
        frames = np.asarray(linearize(frames))
        if frames.shape != plan.frame_shape:
            raise SacError(f"{what}: linearize returned shape {frames.shape}, expected "
                           f"{plan.frame_shape}")
    if out is None:
        out = np.empty(plan.views_shape, np.float32)
    elif out.shape != plan.views_shape or out.dtype != np.float32:
        raise SacError(f"out must be a float32 array of shape {plan.views_shape}")
    for k in range(plan.view_count):
        rectify_view(frames, plan, k, out=out[k])
    return out


def rectify_view(frames: np.ndarray, plan: RectifyPlan, k: int, *, out: np.ndarray,
                 native: np.ndarray | None = None, outside_zero: bool = False) -> np.ndarray:
    """Warp camera ``k``'s region of already checked ``frames`` into reference coordinates.

    Writes ``out`` (rows, cols) float32 and returns it. If ``native`` (rows, cols) uint16 is
    given and the frames are uint16, the warp goes there instead and ``native`` is returned
    (``out`` untouched): sums can be accumulated from it without a float32 copy.
    ``outside_zero``: pixels outside the region hold 0 instead of the nearest border sample
    (OpenCV fills them without interpolating: a warp of a view that sees a small part of the
    grid costs about half); the valid pixels are the same either way.
    """
    border = cv2.BORDER_CONSTANT if outside_zero else cv2.BORDER_REPLICATE
    row0, col0, rows, cols = plan.regions_rc[k]
    crop = frames[plan.physical_index[k], row0:row0 + rows, col0:col0 + cols]
    dsize = (plan.ref_shape_rc[1], plan.ref_shape_rc[0])
    # uint16 and float32 warp exactly enough as they are; uint8 would be rounded to whole
    # grey levels by the warp, so it goes through float32 first.
    if crop.dtype not in (np.uint16, np.float32):
        crop = crop.astype(np.float32)
    if crop.dtype == np.float32:
        cv2.warpPerspective(crop, plan.region_from_ref[k], dsize, dst=out, flags=_WARP_FLAGS,
                            borderMode=border)
        return out
    if native is not None:
        cv2.warpPerspective(crop, plan.region_from_ref[k], dsize, dst=native, flags=_WARP_FLAGS,
                            borderMode=border)
        return native
    np.copyto(out, cv2.warpPerspective(crop, plan.region_from_ref[k], dsize, flags=_WARP_FLAGS,
                                       borderMode=border))
    return out


def saturated_view(frames: np.ndarray, plan: RectifyPlan, k: int, level: float) -> np.ndarray | None:
    """(rows, cols) bool reference pixels of view ``k`` touched by a raw value >= ``level``,
    or None when its region has none (one max() in the common case)."""
    row0, col0, rows, cols = plan.regions_rc[k]
    crop = frames[plan.physical_index[k], row0:row0 + rows, col0:col0 + cols]
    if crop.max() < level:
        return None
    hot = (crop >= level).astype(np.uint8) * 255
    dsize = (plan.ref_shape_rc[1], plan.ref_shape_rc[0])
    # bilinear weights > 0 anywhere a saturated sample contributes
    return cv2.warpPerspective(hot, plan.region_from_ref[k], dsize, flags=_WARP_FLAGS,
                               borderMode=cv2.BORDER_REPLICATE) > 0


def saturation_mask(frames: np.ndarray, plan: RectifyPlan, *, level: float | None = None,
                    what: str = "frame") -> np.ndarray | None:
    """Reference pixels of each view whose interpolation touched a saturated camera pixel.

    Parameters
    ----------
    frames : (count, rows, cols) raw camera frames (before linearisation).
    level : raw value counted as saturated; default the camera format's maximum.

    Returns
    -------
    (V, ref_rows, ref_cols) bool, or None when no region holds a saturated pixel (the
    common case costs one contiguous max() per physical frame).
    """
    frames = check_frames(frames, plan, what)
    level = plan.saturation_level if level is None else float(level)
    result = None
    hot_frame = [bool(frames[i].max() >= level) for i in range(frames.shape[0])]
    for k in range(plan.view_count):
        hot = saturated_view(frames, plan, k, level) if hot_frame[plan.physical_index[k]] else None
        if hot is not None:
            if result is None:
                result = np.zeros(plan.views_shape, bool)
            result[k] = hot
    return result

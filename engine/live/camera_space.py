"""Confocal sums kept in camera space: what a trial needs, precomputed once per plan and depth.

Today's path (``engine.recon.stream``) warps every view of every trial into reference
coordinates and then accumulates. Warping is linear, so the sums can as well be accumulated on
the camera frame itself and rectified only when an image is wanted: a trial then costs a few
passes over the frame and no warp at all. For that, each pattern of the plan is carried into
camera space once: every camera pixel takes the class (dark, extracted, margin) of its nearest
reference pixel through the view's homography, whatever that homography is (plane-induced,
tilted: it comes from ``Calibration.at_depth``).

Rectifying the sums (:func:`rectify_sums`) divides each warped class sum by the warped count of
the same class (normalised convolution). Where a class is constant over a reference pixel's
bilinear footprint (tile interiors) this equals today's result to float rounding; at class
borders a reference pixel averages only the camera samples of its own class, where today's
path blends the lit neighbour into a dark pixel. Margins absorb the difference.

``bin_factor`` 2 averages 2x2 camera pixels before anything else (a box prefilter): four times
less to accumulate where the camera is denser than the reference grid, at the price of the
camera's resolution (the bench says how much it changes the image).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.patterns.fill_model import FillModel
from engine.patterns.sequence import PatternSequence
from engine.recon.rectify import plan_rectification

DARK, EXTRACT, MARGIN, NONE = 0, 1, 2, 255
_WARP = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP


@dataclass(frozen=True)
class CameraView:
    """One virtual camera's crop of the (binned) camera frame.

    physical_index : which physical frame; crop_rc : (row0, col0, rows, cols) in binned pixels;
    crop_from_ref : (3, 3) reference pixels -> crop pixels; near_map : two (rows, cols) float32
    maps, crop pixels -> reference pixels (for nearest look-ups); owned : (rows, cols) bool, crop
    pixels whose centre lies in this camera's region (neighbouring crops may share a binned row).
    """

    physical_index: int
    crop_rc: tuple[int, int, int, int]
    crop_from_ref: np.ndarray
    near_map: tuple[np.ndarray, np.ndarray]
    owned: np.ndarray


@dataclass(frozen=True)
class CameraSpacePlan:
    """Everything a camera-space trial needs, for one calibration (at one depth) and patterns.

    Attributes
    ----------
    calibration : the calibration at the plan's depth.
    bin_factor : 1 or 2.
    frame_shape : (count, rows, cols) of the raw camera frames.
    binned_shape : (count, rows, cols) of the accumulated frames.
    views : V :class:`CameraView`.
    ref_valid : (V, rows, cols) bool, reference pixels each camera sees.
    extract_u8, dark_u8 : (P, count, rows, cols) uint8 camera-space masks of the P patterns.
    ref_extract, ref_dark : (P, rows, cols) bool, the same masks in reference coordinates.
    lit_fraction : (P,) lit fraction of each pattern.
    saturation_level : raw value counted as saturated.
    tiles : per view, ``(physical_index, rows slice, cols slice)`` of the binned pixels it owns
        (disjoint): the only pixels a trial touches, so the frame's border, gaps between
        mirrors and the frame-id card cost nothing.
    fill_model : the patterns' ``fill_model`` (for the lit fractions realised per pixel).
    """

    calibration: Calibration
    bin_factor: int
    frame_shape: tuple[int, int, int]
    binned_shape: tuple[int, int, int]
    views: tuple[CameraView, ...]
    ref_valid: np.ndarray
    extract_u8: np.ndarray
    dark_u8: np.ndarray
    ref_extract: np.ndarray
    ref_dark: np.ndarray
    lit_fraction: np.ndarray
    saturation_level: float
    tiles: tuple = ()
    fill_model: FillModel = FillModel()

    @property
    def ref_shape_rc(self) -> tuple[int, int]:
        return tuple(self.ref_valid.shape[1:])

    @property
    def pattern_count(self) -> int:
        return len(self.lit_fraction)


def _binned_from_frame(b: int) -> np.ndarray:
    """Full-resolution pixel centres -> binned pixel coordinates (box of b x b)."""
    return np.array([[1.0 / b, 0, -(b - 1) / (2.0 * b)], [0, 1.0 / b, -(b - 1) / (2.0 * b)], [0, 0, 1]])


def _camera_view(cam, b: int, binned_rc) -> CameraView:
    row0, col0, rows, cols = (int(v) for v in cam.region_rc)
    r0, c0 = row0 // b, col0 // b
    r1, c1 = min(-(-(row0 + rows) // b), binned_rc[0]), min(-(-(col0 + cols) // b), binned_rc[1])
    frame_from_region = np.array([[1.0, 0, col0], [0, 1.0, row0], [0, 0, 1]])
    crop_from_binned = np.array([[1.0, 0, -c0], [0, 1.0, -r0], [0, 0, 1]])
    crop_from_ref = crop_from_binned @ _binned_from_frame(b) @ frame_from_region @ cam.region_from_ref()
    ref_from_crop = np.linalg.inv(crop_from_ref)
    cc, rr = np.meshgrid(np.arange(c1 - c0, dtype=np.float64), np.arange(r1 - r0, dtype=np.float64))
    w = ref_from_crop[2, 0] * cc + ref_from_crop[2, 1] * rr + ref_from_crop[2, 2]
    map_x = (ref_from_crop[0, 0] * cc + ref_from_crop[0, 1] * rr + ref_from_crop[0, 2]) / w
    map_y = (ref_from_crop[1, 0] * cc + ref_from_crop[1, 1] * rr + ref_from_crop[1, 2]) / w
    # a binned pixel belongs to the region that holds its centre in full resolution
    centre_r = (r0 + np.arange(r1 - r0)) * b + (b - 1) / 2.0
    centre_c = (c0 + np.arange(c1 - c0)) * b + (b - 1) / 2.0
    owned = (((centre_r >= row0) & (centre_r <= row0 + rows - 1))[:, None]
             & ((centre_c >= col0) & (centre_c <= col0 + cols - 1))[None, :])
    return CameraView(int(cam.physical_index), (r0, c0, r1 - r0, c1 - c0), crop_from_ref,
                      (map_x.astype(np.float32), map_y.astype(np.float32)), owned)


def pull_nearest(ref_image: np.ndarray, view: CameraView, *, border: float) -> np.ndarray:
    """(crop rows, cols): each crop pixel takes ``ref_image`` at its nearest reference pixel."""
    return cv2.remap(ref_image, view.near_map[0], view.near_map[1], cv2.INTER_NEAREST,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=border)


def plan_camera_space(calibration: Calibration, patterns: PatternSequence, *,
                      bin_factor: int = 1) -> CameraSpacePlan:
    """Carry every pattern of ``patterns`` into camera space once.

    Parameters
    ----------
    calibration : at the plan's depth (``Calibration.at_depth``); its per-view homographies
        are used as they are.
    patterns : the P patterns the live schedule cycles through.
    bin_factor : 1 (full camera resolution) or 2 (2x2 average first).

    Memory: two uint8 masks per pattern and camera pixel (binned).
    """
    if int(bin_factor) not in (1, 2):
        raise SacError(f"bin_factor={bin_factor}: camera-space accumulation bins by 1 or 2")
    b = int(bin_factor)
    rect = plan_rectification(calibration)  # checks regions and formats, gives validity
    if tuple(patterns.shape_rc) != tuple(rect.ref_shape_rc):
        raise SacError(f"patterns are {patterns.shape_rc[0]}x{patterns.shape_rc[1]}, the "
                       f"calibration's reference grid is {rect.ref_shape_rc[0]}x{rect.ref_shape_rc[1]}")
    count, rows, cols = rect.frame_shape
    binned = (count, rows // b, cols // b)
    views = tuple(_camera_view(cam, b, binned[1:]) for cam in calibration.cameras)
    P = len(patterns)
    extract_u8 = np.zeros((P, *binned), np.uint8)
    dark_u8 = np.zeros((P, *binned), np.uint8)
    ref_extract = np.zeros((P, *rect.ref_shape_rc), bool)
    ref_dark = np.zeros((P, *rect.ref_shape_rc), bool)
    lit_fraction = np.zeros(P)
    for p in range(P):
        lit, extract = patterns.trial(p)
        ref_extract[p], ref_dark[p] = extract, ~lit
        lit_fraction[p] = np.count_nonzero(lit) / lit.size
        classes = np.full(lit.shape, MARGIN, np.uint8)
        classes[extract] = EXTRACT
        classes[~lit] = DARK
        for view in views:
            r0, c0, h, w = view.crop_rc
            label = pull_nearest(classes, view, border=NONE)
            for masks, cls in ((extract_u8, EXTRACT), (dark_u8, DARK)):
                crop = masks[p, view.physical_index, r0:r0 + h, c0:c0 + w]
                crop[view.owned] = (label[view.owned] == cls)
    tiles = []
    for view in views:
        rows_owned, cols_owned = np.flatnonzero(view.owned.any(axis=1)), np.flatnonzero(view.owned.any(axis=0))
        r0, c0 = view.crop_rc[:2]
        tiles.append((view.physical_index, slice(r0 + rows_owned[0], r0 + rows_owned[-1] + 1),
                      slice(c0 + cols_owned[0], c0 + cols_owned[-1] + 1)))
    return CameraSpacePlan(calibration, b, rect.frame_shape, binned, views, rect.valid,
                           extract_u8, dark_u8, ref_extract, ref_dark, lit_fraction,
                           rect.saturation_level, merge_tiles(tiles), patterns.fill_model)


def merge_tiles(tiles) -> tuple:
    """Join tiles that touch along a whole side into one rectangle (regions that tile the
    frame without gaps become one tile): fewer, larger passes per trial, the same pixels."""
    tiles = list(tiles)
    merged = True
    while merged:
        merged = False
        for a in range(len(tiles)):
            for b in range(len(tiles)):
                if a == b:
                    continue
                (ia, ra, ca), (ib, rb, cb) = tiles[a], tiles[b]
                if ia != ib:
                    continue
                if ra == rb and ca.stop == cb.start:
                    joined = (ia, ra, slice(ca.start, cb.stop))
                elif ca == cb and ra.stop == rb.start:
                    joined = (ia, slice(ra.start, rb.stop), ca)
                else:
                    continue
                tiles = [t for k, t in enumerate(tiles) if k not in (a, b)] + [joined]
                merged = True
                break
            if merged:
                break
    return tuple(sorted(tiles, key=lambda t: (t[0], t[1].start, t[2].start)))


def bin_frames(frames: np.ndarray, plan: CameraSpacePlan, *, out: np.ndarray | None = None) -> np.ndarray:
    """(count, rows, cols) frames at the plan's binning, on the plan's tiles (a 2x2 box
    average for bin_factor 2; for 1 the frames themselves, or their tiles copied into ``out``).
    Pixels outside the tiles are left as they were in ``out``."""
    b = plan.bin_factor
    if b == 1 and out is None:
        return frames
    if out is None:
        out = np.empty(plan.binned_shape, frames.dtype)
    for i, rows, cols in plan.tiles:
        if b == 1:
            out[i, rows, cols] = frames[i, rows, cols]
        else:
            cv2.resize(frames[i, rows.start * b:rows.stop * b, cols.start * b:cols.stop * b],
                       (cols.stop - cols.start, rows.stop - rows.start), dst=out[i, rows, cols],
                       interpolation=cv2.INTER_AREA)
    return out


def saturated_tiles(frames: np.ndarray, plan: CameraSpacePlan) -> tuple[np.ndarray | None, float]:
    """(count, rows, cols) bool binned pixels touched by a raw value >= the saturation level
    (inside the tiles), or None when there is none (one max per tile in the common case); and
    the largest raw value in the tiles."""
    level = plan.saturation_level
    hot = None
    b = plan.bin_factor
    peak = 0.0
    for i, rows, cols in plan.tiles:
        crop = frames[i, rows.start * b:rows.stop * b, cols.start * b:cols.stop * b]
        top = float(crop.max())
        peak = max(peak, top)
        if top < level:
            continue
        if hot is None:
            hot = np.zeros(plan.binned_shape, bool)
        over = (crop >= level).astype(np.uint8)
        if b > 1:
            over = cv2.resize(over, (cols.stop - cols.start, rows.stop - rows.start),
                              interpolation=cv2.INTER_AREA) > 0
        hot[i, rows, cols] = over > 0
    return hot, peak


def count_weights(plan: CameraSpacePlan, counts: dict) -> dict:
    """The normalised convolution's denominators, precomputed: for each class, the reference
    counts pulled into camera space (nearest) and warped back; returned as ``inv_n1, inv_n0``
    (V, rows, cols) float32 reciprocals (0 where no sample of the class is near) and the
    ``valid`` mask they leave. They change only when the counts do (never, in a full window of
    a cyclic schedule), so callers cache them."""
    V = len(plan.views)
    rows, cols = plan.ref_shape_rc
    out = {"valid": plan.ref_valid.copy()}
    weight = np.empty((rows, cols), np.float32)
    for n_name in ("n1", "n0"):
        n_ref = counts[n_name].astype(np.float32)
        inverse = np.zeros((V, rows, cols), np.float32)
        for k, view in enumerate(plan.views):
            cv2.warpPerspective(pull_nearest(n_ref, view, border=0.0), view.crop_from_ref,
                                (cols, rows), dst=weight, flags=_WARP,
                                borderMode=cv2.BORDER_REPLICATE)
            ok = weight > 1e-3
            np.divide(1.0, weight, out=inverse[k], where=ok)
            out["valid"][k] &= ok | (n_ref == 0)
        out["inv_" + n_name] = inverse
    return out


def rectify_sums(plan: CameraSpacePlan, sums: dict, weights: dict, *, saturated_cam=None,
                 sa_views=None, response: tuple[float, float] | None = None,
                 trials: int = 0) -> dict:
    """Camera-space class sums -> reference-space class means, (V, rows, cols) float32.

    sums : ``{"S1", "S0", "Sa"}`` (count, rows, cols) float32 camera-space sums;
    weights : :func:`count_weights` of the reference counts.
    saturated_cam : optional (count, rows, cols) bool, camera pixels saturated in a trial.
    sa_views : the views whose ``Sa`` is wanted (default all; the others are left 0): the
        differential estimator needs it only for coaxial views.
    response, trials : an affine camera response ``(offset, gain)`` applied to the means
        (``gain E + offset``) and to ``Sa`` (``gain Sa + trials offset``), float32, each view
        while it is in the cache.

    Returns ``E1, E0`` (the mean of the extracted, dark samples each pixel's bilinear footprint
    saw: normalised convolution), ``Sa`` (the all-trials sum), ``valid`` and ``saturated``.
    """
    V = len(plan.views)
    rows, cols = plan.ref_shape_rc
    E1, E0, Sa = (np.empty((V, rows, cols), np.float32) for _ in range(3))
    saturated = np.zeros((V, rows, cols), bool)
    if response is not None:
        offset, gain = (np.float32(v) for v in response)
        sa_offset = offset * np.float32(trials)
    three = np.empty((rows, cols, 3), np.float32)   # one view's warp, reused by the next
    stacks: dict = {}                                 # crop shape -> its merge buffer
    for k, view in enumerate(plan.views):
        r0, c0, h, w = view.crop_rc
        i = view.physical_index
        # the three class sums warped as the channels of one image: one set of interpolation
        # weights for all (1.5x faster than three warps, equal to float rounding; always three,
        # so an image is the same whichever all-trials sums are wanted; OpenCV's two-channel
        # float path interpolates more coarsely, 0.7% off)
        stack = stacks.get((h, w))
        if stack is None:
            stack = stacks[(h, w)] = np.empty((h, w, 3), np.float32)
        cv2.merge([sums[n][i, r0:r0 + h, c0:c0 + w] for n in ("S1", "S0", "Sa")], dst=stack)
        cv2.warpPerspective(stack, view.crop_from_ref, (cols, rows), dst=three, flags=_WARP,
                            borderMode=cv2.BORDER_REPLICATE)
        # each class mean straight from its channel (no copy of the channel first)
        np.multiply(three[..., 0], weights["inv_n1"][k], out=E1[k])
        np.multiply(three[..., 1], weights["inv_n0"][k], out=E0[k])
        Sa[k] = three[..., 2] if sa_views is None or k in sa_views else 0
        if response is not None:
            for plane in (E1[k], E0[k]):
                plane *= gain
                plane += offset
            Sa[k] *= gain
            Sa[k] += sa_offset
        if saturated_cam is not None:
            hot = saturated_cam[i, r0:r0 + h, c0:c0 + w].astype(np.uint8) * 255
            saturated[k] = cv2.warpPerspective(hot, view.crop_from_ref, (cols, rows), flags=_WARP,
                                               borderMode=cv2.BORDER_REPLICATE) > 0
    return {"E1": E1, "E0": E0, "Sa": Sa, "valid": weights["valid"],
            "saturated": saturated}

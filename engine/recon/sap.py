"""Synthetic aperture photography: combine rectified views; the SAP image of any focal plane.

Views are (V, rows, cols) float32 in reference coordinates with a (V, rows, cols) validity
mask. Combining is per reference pixel over the valid views: mean, median or trimmed mean.
Another focal plane is refocused from the camera frames through its homographies
(``sap_at_plane``, ``views_at_plane``): each view is sampled once.

The median and trimmed mean use a sorting network of ``np.minimum`` / ``np.maximum`` over the
V planes (Batcher's odd-even merge sort, pruned to the ranks needed), run on blocks of rows so
that the planes stay in cache: ``np.median(axis=0)`` partitions each pixel's V values one pixel
at a time and is an order of magnitude slower. Pixels where some view is invalid are sorted
with +inf in the invalid slots and read at their own rank.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.recon.estimate import Estimate
from engine.recon.rectify import (check_frames, plan_rectification, rectify, rectify_view,
                                  spans_mask, valid_spans)

METHODS = ("mean", "median", "trimmed")
_BLOCK_ELEMENTS = 1 << 15  # pixels per block: V planes of this size stay in L2 cache


@lru_cache(maxsize=None)
def sorting_network(n: int) -> tuple[tuple[int, int], ...]:
    """Comparators (i, j), i < j, of Batcher's odd-even merge sort for ``n`` wires.

    Built for the next power of two; comparators touching wires >= n are dropped, which is
    exact when the missing wires hold +inf (they never move).
    """
    size = 1
    while size < n:
        size *= 2
    pairs = []
    p = 1
    while p < size:
        k = p
        while k >= 1:
            for j in range(k % p, size - k, 2 * k):
                for i in range(min(k, size - j - k)):
                    a, b = i + j, i + j + k
                    if a // (2 * p) == b // (2 * p) and b < n:
                        pairs.append((a, b))
            k //= 2
        p *= 2
    return tuple(pairs)


@lru_cache(maxsize=None)
def selection_network(n: int, ranks: tuple[int, ...]) -> tuple[tuple[int, int], ...]:
    """The comparators of :func:`sorting_network` that the outputs at ``ranks`` depend on."""
    needed = set(ranks)
    kept = []
    for a, b in reversed(sorting_network(n)):
        if a in needed or b in needed:
            kept.append((a, b))
            needed.update((a, b))
    return tuple(reversed(kept))


def _run_network(planes: list[np.ndarray], network, spare: np.ndarray) -> list[np.ndarray]:
    """Apply comparators in place; swapping buffers instead of copying."""
    for a, b in network:
        np.minimum(planes[a], planes[b], out=spare)
        np.maximum(planes[a], planes[b], out=planes[b])
        planes[a], spare = spare, planes[a]
    return planes


def _ranked(views: np.ndarray, ranks: tuple[int, ...], reduce) -> np.ndarray:
    """reduce(list of sorted planes at ``ranks``) block by block -> (rows*cols,) float32."""
    V = views.shape[0]
    flat = views.reshape(V, -1)
    out = np.empty(flat.shape[1], np.float32)
    network = selection_network(V, ranks)
    step = _BLOCK_ELEMENTS
    work = np.empty((V + 1, min(step, flat.shape[1])), np.float32)
    for start in range(0, flat.shape[1], step):
        stop = min(start + step, flat.shape[1])
        width = stop - start
        block = work[:, :width]
        block[:V] = flat[:, start:stop]
        planes = _run_network([block[v] for v in range(V)], network, block[V])
        out[start:stop] = reduce([planes[r] for r in ranks])
    return out


def _check(views: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    views = np.asarray(views)
    if views.ndim != 3 or views.shape[0] < 1:
        raise SacError(f"views must be (V, rows, cols), got shape {views.shape}")
    if valid is not None:
        valid = np.asarray(valid, bool)
        if valid.shape != views.shape:
            raise SacError(f"valid has shape {valid.shape}, expected {views.shape}")
        if valid.all():
            valid = None
    return views.astype(np.float32, copy=False), valid


def _median_all_valid(views: np.ndarray) -> np.ndarray:
    V = views.shape[0]
    lo, hi = (V - 1) // 2, V // 2
    if lo == hi:
        return _ranked(views, (lo,), lambda p: p[0])
    return _ranked(views, (lo, hi), lambda p: 0.5 * (p[0] + p[1]))


def _sorted_with_invalid(views: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(V, n) sorted values per pixel, invalid slots +inf at the end."""
    V = views.shape[0]
    data = np.where(valid, views, np.float32(np.inf)).reshape(V, -1)
    if data.shape[1] == 0:
        return data
    spare = np.empty(data.shape[1], np.float32)
    planes = _run_network([data[v].copy() for v in range(V)], sorting_network(V), spare)
    return np.stack(planes)


def combine_views(views: np.ndarray, *, valid: np.ndarray | None = None, method: str = "mean",
                  trim_fraction: float = 0.25) -> Estimate:
    """Combine V views per pixel over the views valid there.

    Parameters
    ----------
    views : (V, rows, cols) float32.
    valid : optional (V, rows, cols) bool (default all valid).
    method : "mean", "median" or "trimmed" (mean after dropping ``floor(k * trim_fraction)``
        of the k valid values at each end).
    trim_fraction : in [0, 0.5).

    Returns
    -------
    Estimate with (rows, cols) float32 image, valid where at least one view was valid.
    """
    if method not in METHODS:
        raise SacError(f"method {method!r} must be one of {METHODS}")
    if not 0.0 <= trim_fraction < 0.5:
        raise SacError(f"trim_fraction={trim_fraction} must be in [0, 0.5)")
    views, valid = _check(views, valid)
    V, rows, cols = views.shape
    count = np.full((rows, cols), V, np.int32) if valid is None else valid.sum(axis=0, dtype=np.int32)
    if method == "mean":
        if valid is None:
            image = views.mean(axis=0, dtype=np.float32)
        else:
            image = np.where(valid, views, 0).sum(axis=0, dtype=np.float32) / np.maximum(count, 1)
    else:
        if method == "median":
            image = _median_all_valid(views).reshape(rows, cols)
        else:
            t = int(np.floor(V * trim_fraction))
            ranks = tuple(range(t, V - t))
            image = _ranked(views, ranks, lambda p: np.sum(p, axis=0) / len(p)).reshape(rows, cols)
        if valid is not None:
            # only pixels missing some view need the slower rank-by-count path
            partial = np.flatnonzero(count.reshape(-1) < V)
            flat = image.reshape(-1)
            flat[partial] = _ranked_with_invalid(views.reshape(V, -1)[:, partial],
                                                 valid.reshape(V, -1)[:, partial],
                                                 count.reshape(-1)[partial], method, trim_fraction)
    ok = count > 0
    return Estimate(np.where(ok, image, 0).astype(np.float32), ok, np.zeros((rows, cols), bool))


def _ranked_with_invalid(views, valid, k, method, trim_fraction) -> np.ndarray:
    """Median or trimmed mean of (V, n) values where pixel i has k[i] valid views -> (n,)."""
    V = views.shape[0]
    srt = _sorted_with_invalid(views, valid)
    if method == "median":
        lo = np.maximum((k - 1) // 2, 0)[None]
        hi = np.clip(k // 2, 0, V - 1)[None]
        image = 0.5 * (np.take_along_axis(srt, lo, 0) + np.take_along_axis(srt, hi, 0))[0]
    else:
        t = np.floor(k * trim_fraction).astype(np.int64)
        finite = np.where(np.isfinite(srt), srt, 0.0).astype(np.float64)
        csum = np.concatenate([np.zeros((1, finite.shape[1])), np.cumsum(finite, axis=0)])
        top = np.take_along_axis(csum, (k - t)[None], 0)[0]
        bottom = np.take_along_axis(csum, t[None], 0)[0]
        image = (top - bottom) / np.maximum(k - 2 * t, 1)
    return np.where(k > 0, image, 0.0).astype(np.float32)


def views_at_plane(frames: np.ndarray, calibration: Calibration, focal_plane: FocalPlane, *,
                   linearize=None, what: str = "camera frame") -> tuple[np.ndarray, np.ndarray]:
    """``(views, valid)``: (V, rows, cols) float32 views of the focal plane ``focal_plane`` from
    camera frames, and (V, rows, cols) bool where each view sees the plane.

    Each view is sampled once, from its camera frame through the homography of that plane
    (``calibration.at_plane``): not rectified on the reference plane and then shifted, which
    would resample twice and be exact only for devices on one aperture plane.

    Parameters
    ----------
    frames : (count, rows, cols) raw camera frames (the calibration's camera format).
    focal_plane : the plane (depth, tilt): ``engine.geometry.plane_induced.FocalPlane``.
    linearize : optional ``frames -> linear light`` (``engine.calib.radiometric.camera_linearizer``).
    """
    plan = plan_rectification(calibration.at_plane(focal_plane))
    views = rectify(frames, plan, linearize=linearize, what=what)
    return views, plan.valid


def sap_at_plane(frames: np.ndarray, calibration: Calibration, focal_plane: FocalPlane, *,
                 method: str = "mean", linearize=None, trim_fraction: float = 0.25) -> Estimate:
    """SAP image of the focal plane ``focal_plane`` from camera frames: the
    :func:`views_at_plane` combined (:func:`combine_views`); the mean streams one view at a
    time (:func:`_streamed_mean`, no (V, rows, cols) array)."""
    at = calibration.at_plane(focal_plane)
    if method == "mean":
        return _streamed_mean(frames, plan_rectification(at, validity=False), linearize=linearize)
    views, valid = views_at_plane(frames, calibration, focal_plane, linearize=linearize,
                                  what="SAP frame")
    return combine_views(views, valid=valid, method=method, trim_fraction=trim_fraction)


def _streamed_mean(frames: np.ndarray, plan, *, linearize=None) -> Estimate:
    """The mean over the valid views, one view at a time: each view's validity from its
    homography (per-row spans, ``valid_spans``), no (V, rows, cols) array, each warped view
    added while it is in cache.

    The rows a view sees whole are added plainly; only the rows it sees in part go through a
    mask. The count is a per-row difference array of the spans, summed once at the end.
    """
    frames = check_frames(frames, plan, "SAP frame")
    if linearize is not None:
        frames = np.asarray(linearize(frames))
    rows, cols = plan.ref_shape_rc
    total = np.zeros((rows, cols), np.float32)
    steps = np.zeros((rows, cols + 1), np.int32)  # +1 where a span starts, -1 after it ends
    view = np.empty((rows, cols), np.float32)
    row_index = np.arange(rows)
    firsts, lasts = valid_spans(plan.region_from_ref, plan.regions_rc, plan.ref_shape_rc)
    for k in range(plan.view_count):
        first, last = firsts[k], lasts[k]
        seen = np.flatnonzero(first <= last)
        if not seen.size:
            continue  # this view does not see the plane inside the grid
        rectify_view(frames, plan, k, out=view, outside_zero=True)
        top, bottom = int(seen[0]), int(seen[-1]) + 1
        whole = np.flatnonzero((first == 0) & (last == cols - 1))
        a, b = (int(whole[0]), int(whole[-1]) + 1) if whole.size else (top, top)
        if b - a != whole.size:  # not one run of whole rows: mask every seen row
            a = b = top
        total[a:b] += view[a:b]
        for r0, r1 in ((top, a), (b, bottom)):
            if r1 > r0:
                mask = spans_mask(first[r0:r1], last[r0:r1], cols)
                np.add(total[r0:r1], view[r0:r1], out=total[r0:r1], where=mask)
        steps[row_index[seen], first[seen]] += 1
        steps[row_index[seen], last[seen] + 1] -= 1
    count = np.cumsum(steps[:, :cols], axis=1, dtype=np.int32)
    ok = count > 0
    image = np.divide(total, count, out=np.zeros_like(total), where=ok)
    return Estimate(image, ok, np.zeros((rows, cols), bool))


def confocal_sap(confocal: Estimate, *, method: str = "mean",
                 trim_fraction: float = 0.25) -> Estimate:
    """Confocal + SAP: per-camera confocal images (V, rows, cols) combined over the cameras.

    The per-view validity (extracted, in view, unsaturated) is respected; the combined
    image is flagged saturated where any view was.
    """
    combined = combine_views(confocal.image, valid=confocal.valid, method=method,
                             trim_fraction=trim_fraction)
    return Estimate(combined.image, combined.valid, confocal.saturated.any(axis=0))

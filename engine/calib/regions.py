"""Where each virtual device lives in a physical frame, found from captures.

A mirror array splits one physical camera (or projector) frame into rectangular regions, one
per mirror. The camera regions are found from a floodlit and a black capture: their
difference is thresholded, split into connected components, and each component's four edges
are placed at the half-height crossing of a profile taken across that edge, so that blur,
noise and vignetting (which makes a global threshold shrink the dim regions) do not bias
them. Per-region probes (one projector region lit at a time) tell which camera region sees
which projector region. Regions are ``region_rc = (row0, col0, rows, cols)``.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.errors import SacError
from engine.geometry.homography import apply_homography

Region = tuple[int, int, int, int]


def region_iou(a: Region, b: Region) -> float:
    """Intersection over union of two ``(row0, col0, rows, cols)`` rectangles."""
    r0, c0 = max(a[0], b[0]), max(a[1], b[1])
    r1, c1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0, r1 - r0) * max(0, c1 - c0)
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def _crossing(profile: np.ndarray, *, pad: int, inner: int) -> float:
    """Index (fractional) where ``profile`` (outside -> inside) crosses half height.

    The profile starts ``pad`` samples outside the rough edge; the plateau is the median of
    the ``inner`` samples starting 4 past the rough edge, the background the minimum outside.
    """
    bg = float(profile[:pad].min())
    plateau = float(np.median(profile[pad + 4:pad + 4 + inner]))
    if plateau <= bg:
        return float(pad)
    level = 0.5 * (bg + plateau)
    above = np.flatnonzero(profile[:pad + 4 + inner] >= level)
    i = int(above[0]) if len(above) else pad
    if i == 0:
        return 0.0
    lo, hi = profile[i - 1], profile[i]
    return i - 1 + float((level - lo) / (hi - lo)) if hi > lo else float(i)


def _refine(diff: np.ndarray, box: tuple[int, int, int, int], pad: int) -> Region:
    """Sub-pixel edges of one component; ``box`` is OpenCV's (x, y, w, h)."""
    x, y, w, h = box
    rows_total, cols_total = diff.shape
    inner_c, inner_r = max(1, min(12, w // 3)), max(1, min(12, h // 3))
    band_r = slice(y + h // 4, y + h - h // 4 or y + 1)  # central rows, away from corners
    band_c = slice(x + w // 4, x + w - w // 4 or x + 1)
    padded = cv2.copyMakeBorder(diff, pad, pad + 20, pad, pad + 20, cv2.BORDER_REPLICATE)
    col_prof = np.median(padded[band_r.start + pad:band_r.stop + pad], axis=0)
    row_prof = np.median(padded[:, band_c.start + pad:band_c.stop + pad], axis=1)
    n_c, n_r = pad + 4 + inner_c, pad + 4 + inner_r
    # index p in a padded profile is frame coordinate p - pad; the edge between pixels
    # k-1 and k sits at coordinate k - 0.5
    left = _crossing(col_prof[x:x + n_c], pad=pad, inner=inner_c) + x - pad
    right = x + w - 1 + pad - _crossing(col_prof[x + w - 1 + 2 * pad - n_c + 1:x + w + 2 * pad][::-1],
                                        pad=pad, inner=inner_c)
    top = _crossing(row_prof[y:y + n_r], pad=pad, inner=inner_r) + y - pad
    bottom = y + h - 1 + pad - _crossing(row_prof[y + h - 1 + 2 * pad - n_r + 1:y + h + 2 * pad][::-1],
                                         pad=pad, inner=inner_r)
    col0 = int(np.clip(np.floor(left + 0.5 + 0.5), 0, cols_total - 1))
    col1 = int(np.clip(np.floor(right - 0.5 + 0.5), col0, cols_total - 1))
    row0 = int(np.clip(np.floor(top + 0.5 + 0.5), 0, rows_total - 1))
    row1 = int(np.clip(np.floor(bottom - 0.5 + 0.5), row0, rows_total - 1))
    return (row0, col0, row1 - row0 + 1, col1 - col0 + 1)


def find_regions(flood: np.ndarray, black: np.ndarray, *, seed_fraction: float = 0.1, local_px: int = 31,
                 min_area_px: int = 64, expected: int | None = None, pad_px: int = 6,
                 name: str = "camera") -> list[Region]:
    """Rectangular lit regions of one physical frame.

    Parameters
    ----------
    flood, black : (rows, cols) captures (any numeric dtype) with everything lit / dark.
    seed_fraction : components are seeded where ``flood - black`` exceeds this fraction of
        its 99.9th percentile (low, so that vignetted regions are still found) and half
        its maximum within ``local_px``; the edges are then placed at each region's own
        half height.
    min_area_px : smaller components are noise and dropped.
    expected : if given, the number of regions there must be.
    pad_px : how far outside a rough edge the background is looked for (less than the gap
        between regions works best).
    name : the device, for error messages.

    Returns
    -------
    list of ``(row0, col0, rows, cols)``, sorted top to bottom then left to right.
    """
    flood = np.asarray(flood)
    black = np.asarray(black)
    if flood.ndim != 2 or flood.shape != black.shape:
        raise SacError(f"{name}: flood and black must be matching (rows, cols) frames, got "
                       f"{flood.shape} and {black.shape}")
    diff = flood.astype(np.float32) - black.astype(np.float32)
    top = float(np.percentile(diff, 99.9))
    if not top > 0:
        raise SacError(f"{name}: the flood capture is no brighter than the black one "
                       f"(is the projector on and the exposure right?)")
    smooth = cv2.GaussianBlur(diff, (0, 0), 1.0)
    # half of the local maximum separates neighbours across narrow gaps, even where
    # vignetting has dimmed them below any global threshold that would still split the
    # bright centre; the global floor keeps the dark background out
    local_max = cv2.dilate(smooth, np.ones((local_px, local_px), np.uint8))
    seed = ((smooth > 0.5 * local_max) & (smooth > seed_fraction * top)).astype(np.uint8)
    seed = cv2.morphologyEx(seed, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, _, stats, _ = cv2.connectedComponentsWithStats(seed, connectivity=4)
    boxes = [tuple(int(v) for v in stats[i, :4]) for i in range(1, n)
             if stats[i, cv2.CC_STAT_AREA] >= min_area_px]
    if not boxes:
        raise SacError(f"{name}: no lit region of at least {min_area_px} px found in flood - black")
    regions = []
    for box in boxes:
        region = _refine(diff, box, pad_px)
        for _ in range(3):  # a dim or fragmented seed can be far off: refine from the refined
            box = (region[1], region[0], region[3], region[2])
            again = _refine(diff, box, pad_px)
            if again == region:
                break
            region = again
        regions.append(region)
    if expected is not None and len(regions) != expected:
        raise SacError(f"{name}: found {len(regions)} lit regions, expected {expected} "
                       f"(check the mirrors' alignment, the exposure or min_area_px)")
    # raster order with a tolerance of a third of a region height for "same row"
    tol = max(1, int(np.median([r[2] for r in regions]) // 3))
    return sorted(regions, key=lambda r: (round(r[0] / tol), r[1]))


def probe_frames(regions_rc, *, shape_rc: tuple[int, int], dtype: str = "uint8") -> np.ndarray:
    """One frame per region with only that region lit: (n, rows, cols) of ``dtype``."""
    frames = np.zeros((len(regions_rc), *shape_rc), dtype)
    for k, (r0, c0, h, w) in enumerate(regions_rc):
        frames[k, r0:r0 + h, c0:c0 + w] = np.iinfo(dtype).max
    return frames


def probe_response(captures: np.ndarray, black: np.ndarray, regions_rc) -> np.ndarray:
    """Mean of (capture - black) inside each region, for each probe capture.

    Returns (n_probes, n_regions) float64.
    """
    caps = np.asarray(captures, np.float32) - np.asarray(black, np.float32)
    return np.array([[float(c[r0:r0 + h, c0:c0 + w].mean()) for (r0, c0, h, w) in regions_rc]
                     for c in caps])


def assign_probes(response: np.ndarray, *, min_ratio: float = 2.0, name: str = "probes") -> np.ndarray:
    """For each probe, the region that responds most; refused if ambiguous or not one-to-one.

    Returns (n_probes,) int.
    """
    resp = np.asarray(response, float)
    best = resp.argmax(axis=1)
    ordered = np.sort(resp, axis=1)
    for k in range(len(resp)):
        second = ordered[k, -2] if resp.shape[1] > 1 else 0.0
        if not ordered[k, -1] > min_ratio * max(second, 0.0) or ordered[k, -1] <= 0:
            raise SacError(f"{name}: probe {k} lights no region clearly (best {ordered[k, -1]:.3g}, "
                           f"next {second:.3g}; need a ratio of {min_ratio:g})")
    if len(set(best.tolist())) != len(best):
        raise SacError(f"{name}: two probes light the same region ({best.tolist()})")
    return best


def region_through_homography(region_rc: Region, dst_from_src: np.ndarray, *,
                              shape_rc: tuple[int, int]) -> Region:
    """Bounding rectangle of a region mapped through a homography, clipped to ``shape_rc``.

    For a coaxial projector and camera the physical frames are related by one homography,
    so the projector regions follow from the camera regions.
    """
    r0, c0, h, w = region_rc
    corners = np.array([[c0 - 0.5, r0 - 0.5], [c0 + w - 0.5, r0 - 0.5],
                        [c0 - 0.5, r0 + h - 0.5], [c0 + w - 0.5, r0 + h - 0.5]])
    mapped = apply_homography(dst_from_src, corners)
    # the mapped outline's edges sit at k - 0.5 of the first pixel and k + 0.5 of the last
    first = np.floor(mapped.min(axis=0) + 0.5 + 0.5).astype(int)
    last = np.floor(mapped.max(axis=0) - 0.5 + 0.5).astype(int)
    first = np.clip(first, 0, [shape_rc[1] - 1, shape_rc[0] - 1])
    last = np.clip(last, first, [shape_rc[1] - 1, shape_rc[0] - 1])
    return (int(first[1]), int(first[0]), int(last[1] - first[1] + 1), int(last[0] - first[0] + 1))

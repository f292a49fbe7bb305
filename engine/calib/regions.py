"""Where each virtual device lives in a physical frame, found from captures.

A mirror array splits one physical camera (or projector) frame into rectangular regions, one
per mirror. The camera regions are found from a floodlit and a black capture: their
difference is thresholded against half its local maximum (which separates neighbours across
narrow gaps even where vignetting dims them), split into connected components, and each
component's four edges are refined on the mean profile across that edge: a walk outward
while the light continues (parts of a mirror may see the screen lit by only a few
projectors), then the steepest rise, which is the centre of a blurred step whatever the blur. Per-region probes (one projector region lit at a time) tell which camera region sees
which projector region. Regions are ``region_rc = (row0, col0, rows, cols)``.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.errors import SacError
from engine.geometry.homography import apply_homography

Region = tuple[int, int, int, int]
SMOOTH = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0  # binomial: symmetric, so no shift


def region_iou(a: Region, b: Region) -> float:
    """Intersection over union of two ``(row0, col0, rows, cols)`` rectangles."""
    r0, c0 = max(a[0], b[0]), max(a[1], b[1])
    r1, c1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0, r1 - r0) * max(0, c1 - c0)
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def _steepest(profile: np.ndarray) -> float:
    """Fractional index of the steepest rise in ``profile`` (ordered outside -> inside).

    The profile is smoothed by a 5-tap binomial (symmetric: no shift); the gradient sample
    between ``i`` and ``i + 1`` sits at ``i + 0.5`` and its peak is refined by a parabola. For
    a blurred step this is the step's centre whatever the blur; where a dim first step is
    followed by a slow ramp (parts of a mirror lit by only some projectors) it is the
    mirror's sharp boundary, not a half-height point inside.
    """
    smooth = np.convolve(profile, SMOOTH, mode="valid")  # index i -> profile i + len(SMOOTH) // 2
    grad = np.diff(smooth)
    k = int(np.argmax(grad))
    shift = 0.0
    if 0 < k < len(grad) - 1:
        a, b, c = grad[k - 1], grad[k], grad[k + 1]
        denom = a - 2 * b + c
        shift = float(np.clip(0.5 * (a - c) / denom, -0.5, 0.5)) if denom < 0 else 0.0
    return k + len(SMOOTH) // 2 + 0.5 + shift


def _extend(profile: np.ndarray, start: int, step: int, *, inside_level: float,
            max_px: int = 48) -> int:
    """Walk outward from ``start`` (a padded-profile index) while the light continues.

    A seed can stop short of a region's edge where part of the region is dimly lit (lit
    by only some projectors, say). The walk goes on while the profile stays above 4% of
    the way from the darkest value nearby to ``inside_level`` and does not rise again (the
    gap before a neighbour); it returns the outermost index still lit.
    """
    lo, hi = (max(0, start - max_px), start + 1) if step < 0 else (start, min(len(profile), start + max_px + 1))
    window = profile[lo:hi]
    floor = float(window.min())
    # the profile's own noise (robust, from sample-to-sample differences) keeps the walk
    # from wandering through a noisy dark background
    noise = 1.4826 * float(np.median(np.abs(np.diff(window) - np.median(np.diff(window))))) / np.sqrt(2)
    lit = floor + max(0.04 * (inside_level - floor), 4.0 * noise)
    rise = max(0.05 * (inside_level - floor), 4.0 * noise)
    i, running = start, float(profile[start])
    while lo <= i + step < hi:
        v = float(profile[i + step])
        if v < lit or v > running + rise:
            break
        running = min(running, v)
        i += step
    return i


def _refine(diff: np.ndarray, box: tuple[int, int, int, int], pad: int) -> Region:
    """Sub-pixel edges of one component; ``box`` is OpenCV's (x, y, w, h)."""
    x, y, w, h = box
    rows_total, cols_total = diff.shape
    inner_c, inner_r = max(1, min(12, w // 3)), max(1, min(12, h // 3))
    P = pad + 64  # room for the outward walk
    padded = cv2.copyMakeBorder(diff, P, P, P, P, cv2.BORDER_REPLICATE)
    band_r = slice(y + 2 + P, y + h - 2 + P if h > 4 else y + h + P)
    band_c = slice(x + 2 + P, x + w - 2 + P if w > 4 else x + w + P)
    # the mean across the whole side: unbiased by noise, and a mirror's straight edge adds up
    # to one sharp step even where the scene lights only part of that side
    col_prof = padded[band_r].mean(axis=0)
    row_prof = padded[:, band_c].mean(axis=1)

    def edges(prof, first, last, inner):
        """Frame coordinates of the low and high edges of [first, last] along ``prof``."""
        lo_in = float(np.median(prof[first + P + 4:first + P + 4 + inner]))
        hi_in = float(np.median(prof[last + P - 3 - inner:last + P - 3]))
        a = _extend(prof, first + P, -1, inside_level=lo_in)  # padded index, outermost lit
        b = _extend(prof, last + P, +1, inside_level=hi_in)
        seg_lo = prof[a - pad:a + pad + 4]
        seg_hi = prof[b - pad - 3:b + pad + 1][::-1]
        low = a - pad + _steepest(seg_lo) - P  # frame coordinate; pixels k-1 | k meet at k - 0.5
        high = b + pad - _steepest(seg_hi) - P
        return low, high

    left, right = edges(col_prof, x, x + w - 1, inner_c)
    top, bottom = edges(row_prof, y, y + h - 1, inner_r)
    col0 = int(np.clip(np.floor(left + 0.5 + 0.5), 0, cols_total - 1))
    col1 = int(np.clip(np.floor(right - 0.5 + 0.5), col0, cols_total - 1))
    row0 = int(np.clip(np.floor(top + 0.5 + 0.5), 0, rows_total - 1))
    row1 = int(np.clip(np.floor(bottom - 0.5 + 0.5), row0, rows_total - 1))
    return (row0, col0, row1 - row0 + 1, col1 - col0 + 1)


def find_regions(flood: np.ndarray, black: np.ndarray, *, seed_fraction: float = 0.1, local_px: int = 31,
                 min_area_px: int = 64, min_area_fraction: float = 0.1,
                 expected: int | None = None, pad_px: int = 6, exclude_rc=(),
                 name: str = "camera") -> list[Region]:
    """Rectangular lit regions of one physical frame.

    Parameters
    ----------
    flood, black : (rows, cols) captures (any numeric dtype) with everything lit / dark.
    seed_fraction : components are seeded where ``flood - black`` exceeds this fraction of
        its 99.9th percentile (low, so that vignetted regions are still found) and half
        its maximum within ``local_px``; the edges are then placed at each region's own
        half height.
    min_area_px, min_area_fraction : components smaller than this many pixels, or than
        this fraction of the largest component, are noise or stray light and dropped.
    expected : if given, the number of regions there must be.
    pad_px : how far outside a rough edge the background is looked for (less than the gap
        between regions works best).
    exclude_rc : rectangles ``(row0, col0, rows, cols)`` to ignore, e.g. the frame-id card
        (``Calibration.frame_id["camera_rc"]``), which a flood lights too.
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
    for r0, c0, h, w in exclude_rc:
        diff[max(r0, 0):r0 + h, max(c0, 0):c0 + w] = 0.0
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
    areas = stats[1:, cv2.CC_STAT_AREA]
    floor = max(min_area_px, min_area_fraction * (areas.max() if len(areas) else 0))
    boxes = [tuple(int(v) for v in stats[i, :4]) for i in range(1, n)
             if stats[i, cv2.CC_STAT_AREA] >= floor]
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
                              shape_rc: tuple[int, int], min_overlap_px: float | None = None) -> Region:
    """Bounding rectangle of a region mapped through a homography, clipped to ``shape_rc``.

    For a coaxial projector and camera the physical frames are related by one homography,
    so the projector regions follow from the camera regions. By default a pixel belongs to
    the result if its centre is inside the mapped outline; with ``min_overlap_px`` it
    belongs if its cell overlaps the outline by more than that (the cover of the outline:
    right when the source region holds only the pixels wholly inside a mirror's image and
    the destination pixels are larger).
    """
    r0, c0, h, w = region_rc
    corners = np.array([[c0 - 0.5, r0 - 0.5], [c0 + w - 0.5, r0 - 0.5],
                        [c0 - 0.5, r0 + h - 0.5], [c0 + w - 0.5, r0 + h - 0.5]])
    mapped = apply_homography(dst_from_src, corners)
    lo, hi = mapped.min(axis=0), mapped.max(axis=0)
    # pixel k covers [k - 0.5, k + 0.5]
    if min_overlap_px is None:
        first = np.floor(lo + 0.5 + 0.5).astype(int)
        last = np.floor(hi - 0.5 + 0.5).astype(int)
    else:
        first = np.floor(lo - 0.5 + min_overlap_px).astype(int) + 1
        last = np.ceil(hi + 0.5 - min_overlap_px).astype(int) - 1
    first = np.clip(first, 0, [shape_rc[1] - 1, shape_rc[0] - 1])
    last = np.clip(last, first, [shape_rc[1] - 1, shape_rc[0] - 1])
    return (int(first[1]), int(first[0]), int(last[1] - first[1] + 1), int(last[0] - first[0] + 1))

"""Patterns designed for a rig: the collision structure of its parallax, coloured.

A point B at depth ``d`` off the focal plane, seen by camera ``i`` through reference pixel x,
is lit by projector ``j`` through the focal-plane point ``G_ij(d) x`` (the exact plane-induced
maps, ``engine.geometry.plane_induced``). x is extracted with its tile ``a``; ``G_ij(d) x`` lies
in tile ``a + delta``. Over the trials the residual B leaves in x's confocal value is, per
projector, ``(G_{a, a+delta} / n1 - f)``: the overlap of the two tiles' sequences. It vanishes
when ``G = N f^2``, which orthogonal codes give for tiles of different colours
(``engine.patterns.codes``); tiles of one colour (and ``delta = 0``, the hot spot) add
``(1 - f)`` each. So a lattice colouring in which no tile difference ``delta`` the rig produces
over the depth range joins two tiles of one colour leaves no pattern-induced residual there;
with fewer colours than that, the best colouring minimises the share of ray incidences that
land on a tile of their own colour. Calibrations are used through their attributes
(``projectors``, ``cameras``, ``center_px``, ``ref_px_mm``, ``ref_shape_rc``,
``focal_distance_mm``), so this module stays below ``engine.calib``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane, ref_from_plane_view
from engine.patterns.codes import MAX_ORDER, check_code, hadamard_orders, smallest_order

FIELD_POINTS = (0.1, 0.5, 0.9)  # fractions of the grid where the parallax is sampled (3 x 3)


def _maps(calibration, depth_mm: float):
    """{device id: (3, 3) ref_from_plane_view} of every device for the plane at ``depth_mm``."""
    n, e = FocalPlane(float(depth_mm)).plane_px(ref_px_mm=calibration.ref_px_mm,
                                               ref_shape_rc=calibration.ref_shape_rc)
    c_ref = np.mean([calibration.center_px(p) for p in calibration.projectors], axis=0)
    return [ref_from_plane_view(calibration.center_px(d), c_ref, n, e)
            for d in calibration.projectors + calibration.cameras]


def off_plane_maps(calibration, depth_mm: float, *, camera: int, focal_depth_mm: float = 0.0):
    """[(j, G)]: for every projector j but the camera's coaxial one, the (3, 3) homography
    from the focal-plane pixel x (col, row, 1) where ``camera`` sees a point ``depth_mm`` in
    front of the focal plane to where projector j's ray through that point meets the focal
    plane."""
    M = len(calibration.projectors)
    at_f = _maps(calibration, focal_depth_mm)
    at_d = _maps(calibration, focal_depth_mm + float(depth_mm))
    cam = M + int(camera)
    to_point = np.linalg.solve(at_d[cam], at_f[cam])
    coax = calibration.cameras[int(camera)].coaxial_with
    return [(j, np.linalg.solve(at_f[j], at_d[j] @ to_point)) for j in range(M) if j != coax]


def check_depth_range(calibration, depth_range_mm, *, focal_depth_mm: float = 0.0) -> tuple[float, float]:
    """(lo, hi) checked against what the rig can see: lo < hi and the whole range in front of
    every device (``SacError`` saying the reachable depths otherwise)."""
    try:
        lo, hi = (float(v) for v in depth_range_mm)
    except (TypeError, ValueError):
        raise SacError(f"depth range {depth_range_mm!r}: expected LO:HI in mm") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise SacError(f"depth range {lo:g}:{hi:g} mm: expected finite LO < HI")
    nearest = min(float(calibration.center_px(d)[2]) * calibration.ref_px_mm
                  for d in calibration.projectors + calibration.cameras)
    reach = 0.95 * nearest - float(focal_depth_mm)  # a plane at the devices sees nothing
    if hi >= reach:
        raise SacError(f"depth range {lo:g}:{hi:g} mm: the rig {calibration.rig_name!r} reaches "
                       f"depths below {reach:.0f} mm in front of the focal plane (its nearest "
                       f"device is {nearest:.0f} mm from the reference plane)")
    return lo, hi


_CACHE: list = []  # [(calibration, key, result)]: the GUI re-designs on every edit


def collision_weights(calibration, *, depth_range_mm, tile_px: int, focal_depth_mm: float = 0.0,
                      cameras=None) -> tuple[np.ndarray, np.ndarray]:
    """The tile differences the rig produces over the depth range, and how often.

    Samples depths uniformly over the range (finer than a quarter tile of parallax), the
    3 x 3 ``FIELD_POINTS`` of the grid, every camera of ``cameras`` (default all) and every
    projector but its coaxial one; the point's position inside its tile is uniform, so a
    parallax ``D`` (px) lands ``floor(D / w)`` or one more tiles away along each axis with
    the fractional part's weights.

    Returns
    -------
    deltas : int (K, 2) tile differences (d_row, d_col), (0, 0) included (the hot spot).
    weights : float (K,), summing to 1: each difference's share of the ray incidences.
    """
    lo, hi = check_depth_range(calibration, depth_range_mm, focal_depth_mm=focal_depth_mm)
    key = (lo, hi, int(tile_px), float(focal_depth_mm), None if cameras is None else tuple(cameras))
    for held, k, result in _CACHE:
        if held is calibration and k == key:
            return result
    result = _collision_weights(calibration, lo, hi, tile_px, focal_depth_mm, cameras)
    _CACHE[:] = _CACHE[-3:] + [(calibration, key, result)]
    return result


def _collision_weights(calibration, lo, hi, tile_px, focal_depth_mm, cameras):
    if len(calibration.projectors) < 2:
        raise SacError(f"the rig {calibration.rig_name!r} has {len(calibration.projectors)} "
                       f"projector: designs for a synthetic aperture need >= 2 (one projector "
                       f"is scanned: families scan or multispot)")
    rows, cols = calibration.ref_shape_rc
    pts = np.array([[c * (cols - 1), r * (rows - 1), 1.0] for r in FIELD_POINTS for c in FIELD_POINTS])
    chosen = range(len(calibration.cameras)) if cameras is None else [int(c) for c in cameras]
    w = float(tile_px)

    def parallax(depths):
        out = []
        for d in depths:
            for cam in chosen:
                for _, G in off_plane_maps(calibration, d, camera=cam, focal_depth_mm=focal_depth_mm):
                    y = pts @ G.T
                    out.append(y[:, :2] / y[:, 2:] - pts[:, :2])
        return np.concatenate(out)  # (samples, 2) (col, row)

    ends = np.abs(parallax([lo, hi])).max()
    count = int(np.clip(np.ceil(4.0 * ends / w) + 1, 9, 257))
    D = parallax(np.linspace(lo, hi, count))[:, ::-1] / w   # (row, col) in tiles
    k = np.floor(D)
    frac = D - k
    deltas, weights = [], []
    for dr in (0, 1):
        for dc in (0, 1):
            deltas.append(k + np.array([dr, dc]))
            weights.append(np.where(dr, frac[:, 0], 1 - frac[:, 0]) * np.where(dc, frac[:, 1], 1 - frac[:, 1]))
    deltas = np.concatenate(deltas).astype(np.int64)
    weights = np.concatenate(weights)
    keep = weights > 1e-9
    uniq, inverse = np.unique(deltas[keep], axis=0, return_inverse=True)
    summed = np.bincount(inverse.ravel(), weights=weights[keep], minlength=len(uniq))
    share = summed / summed.sum()
    uniq.setflags(write=False)
    share.setflags(write=False)
    return uniq, share


def _candidates(K: int) -> np.ndarray:
    """(a, b) steps of the lattice colourings mod K, one per kernel up to units (a few more)."""
    steps = [(1, b) for b in range(K)] + [(a, 1) for a in range(K) if np.gcd(a, K) != 1]
    return np.array(steps, np.int64)


def same_colour_share(deltas, weights, *, colours: int, step_rc) -> float:
    """Share of the off-hot-spot incidences whose tile has the extracted tile's colour."""
    a, b = step_rc
    hit = ((a * deltas[:, 0] + b * deltas[:, 1]) % colours == 0) & np.any(deltas != 0, axis=1)
    return float(weights[hit].sum())


def best_colouring(deltas, weights, *, colours: int) -> tuple[tuple[int, int], float]:
    """The lattice colouring mod ``colours`` with the least same-colour share, and that share."""
    nonzero = np.any(deltas != 0, axis=1)
    d, w = deltas[nonzero], weights[nonzero]
    if colours == 1 or d.size == 0:
        return (0, 0) if colours == 1 else (1, 0), float(w.sum()) if colours == 1 else 0.0
    steps = _candidates(colours)
    shares = ((steps @ d.T) % colours == 0).astype(np.float64) @ w
    best = int(np.argmin(shares))
    return (int(steps[best][0]), int(steps[best][1])), float(shares[best])


def fewest_colours(deltas, weights, *, most: int = MAX_ORDER - 1) -> int | None:
    """The fewest lattice colours that leave no same-colour collision (None above ``most``)."""
    nonzero = np.any(deltas != 0, axis=1)
    d = deltas[nonzero]
    if d.size == 0:
        return 1
    # a difference along one line of tiles needs that many colours: the search starts there
    K = max(2, int(np.abs(d).max(axis=0).min()) + 1)
    while K <= most:
        steps = _candidates(K)
        if np.any(~np.any((steps @ d.T) % K == 0, axis=1)):
            return K
        K += 1
    return None


@dataclass(frozen=True)
class RigDesign:
    """A design for a rig and a depth range, and what it predicts.

    options : keyword arguments of ``generate("designed", ...)`` (besides shape, tiles, seed).
    trials, order, sets : N = order * sets.
    colours, step_rc : the lattice colouring ``(a r + b c) mod colours``.
    same_colour_share : share of the off-plane ray incidences over the range (beyond the
        hot spot's own tile) that land on a tile of the extracted tile's colour; each adds
        ``(1 - f) W / M'`` to the residual. 0: no pattern-induced residual in the range.
    hot_spot_share : share landing in the extracted tile itself (the depth of field).
    exact_trials : the fewest trials with ``same_colour_share = 0`` (None: above the limit).
    """

    options: dict
    trials: int
    order: int
    sets: int
    colours: int
    step_rc: tuple[int, int]
    same_colour_share: float
    hot_spot_share: float
    exact_trials: int | None
    depth_range_mm: tuple[float, float]
    rig_name: str
    notes: dict = field(default_factory=dict)

    def lines(self) -> list[str]:
        """The prediction as ``label: value`` lines (``sac patterns --design``, the GUI)."""
        exact = (f"{self.exact_trials}" if self.exact_trials else f"> {MAX_ORDER}")
        return [f"design: rig {self.rig_name}, depths {self.depth_range_mm[0]:g}:"
                f"{self.depth_range_mm[1]:g} mm",
                f"code: {self.sets} set(s) of a Hadamard order {self.order} = {self.trials} trials, "
                f"{self.colours} colours, step {self.step_rc[0]},{self.step_rc[1]}",
                f"predicted same-colour share: {self.same_colour_share:.4f}",
                f"hot-spot share: {self.hot_spot_share:.4f}",
                f"fewest trials for zero predicted residual: {exact}"]


def design_for_rig(calibration, *, depth_range_mm, trials: int, tile_px: int,
                   focal_depth_mm: float = 0.0, cameras=None, exact: bool = False) -> RigDesign:
    """The design of ``trials`` trials with the least predicted off-plane residual.

    Every split of ``trials`` into sets of a Hadamard order ``N`` (``N`` divides ``trials``)
    gets its best lattice colouring with up to ``N - 1`` colours; the least same-colour share
    wins, ties going to more sets (more grid offsets: every pixel extracted). ``exact``:
    refuse (``SacError`` naming the fewest trials) a budget that leaves a same-colour share.
    """
    orders = [n for n in hadamard_orders() if trials % n == 0]
    if not orders:
        raise SacError(f"trials={trials}: the designed family takes a multiple of a Hadamard "
                       f"order ({', '.join(map(str, hadamard_orders()[:8]))}, ...)")
    deltas, weights = collision_weights(calibration, depth_range_mm=depth_range_mm,
                                        tile_px=tile_px, focal_depth_mm=focal_depth_mm,
                                        cameras=cameras)
    need = fewest_colours(deltas, weights)
    exact_trials = smallest_order(need) if need is not None else None
    if exact and (exact_trials is None or trials < exact_trials or
                  not any(n >= exact_trials for n in orders)):
        raise SacError(f"trials={trials} leaves same-colour collisions over "
                       f"{depth_range_mm[0]:g}:{depth_range_mm[1]:g} mm: zero predicted residual "
                       f"needs trials >= {exact_trials or f'> {MAX_ORDER}'} (a multiple of it)")
    best = None
    for order in orders:
        top = order - 1 if need is None else min(order - 1, need)
        for K in range(max(2, top - 2), top + 1):  # the most colours, or the fewest exact ones
            step, share = best_colouring(deltas, weights, colours=K)
            key = (round(share, 9), -(trials // order))
            if best is None or key < best[0]:
                best = (key, order, K, step, share)
    _, order, K, step, share = best
    check_code(trials, colours=K, order=order)
    hot = float(weights[np.all(deltas == 0, axis=1)].sum())
    lo, hi = (float(v) for v in depth_range_mm)
    options = {"colours": K, "colour_step": list(step), "code_order": order,  # replayable
               "design": {"rig": calibration.rig_name, "depth_range_mm": [lo, hi],
                          "focal_depth_mm": float(focal_depth_mm),
                          "same_colour_share": share}}
    return RigDesign(options, trials, order, trials // order, K, step, share, hot, exact_trials,
                     (lo, hi), calibration.rig_name)


def predicted_residual(seq, calibration, depth_mm: float, *, camera: int,
                       focal_depth_mm: float = 0.0, blur_px=None) -> np.ndarray:
    """float32 (rows, cols): the normalised estimator's relative residual ``C / ((1 - f) F)``
    that an unoccluded uniform plane ``depth_mm`` in front of the focal plane leaves at each
    pixel of ``camera``'s confocal image under ``seq`` (any family), with equal projector
    shares and no noise: ``(mean_j S1_j / n1 - f) / (1 - f)``, ``S1_j(x) = sum_t m_t(x)
    (K * L_t)(G_ij x)`` over the projectors whose ray lands on the pattern. ``blur_px``: the
    (sigma cols, sigma rows) reference px of the Gaussian ``K`` the light arrives through (a
    coaxial pattern probe's fit on that surface, ``ConfocalAccumulator.coaxial_blur_px``);
    None: sharp. NaN where x is never extracted or no projector's ray lands.
    """
    rows, cols = seq.shape_rc
    maps = off_plane_maps(calibration, depth_mm, camera=camera, focal_depth_mm=focal_depth_mm)
    flags = (cv2.INTER_NEAREST if blur_px is None else cv2.INTER_LINEAR) | cv2.WARP_INVERSE_MAP
    ones = np.ones((rows, cols), np.uint8)
    inside = [cv2.warpPerspective(ones, G, (cols, rows), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP) > 0
              for _, G in maps]
    landed = np.sum(inside, axis=0).astype(np.float64)
    n1 = np.zeros((rows, cols), np.float64)
    s1 = np.zeros((rows, cols), np.float64)
    for t in range(len(seq)):
        lit, extract = seq.trial(t)
        light = lit.astype(np.float32)
        if blur_px is not None:
            light = cv2.GaussianBlur(light, (0, 0), sigmaX=float(blur_px[0]), sigmaY=float(blur_px[1]),
                                     borderType=cv2.BORDER_CONSTANT)
        n1 += extract
        hits = np.zeros((rows, cols), np.float64)
        for (_, G), ok in zip(maps, inside):
            hits += cv2.warpPerspective(light, G, (cols, rows), flags=flags) * ok
        s1 += extract * hits
    f = float(seq.fill)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = (s1 / (n1 * landed) - f) / (1.0 - f)
    r[(n1 == 0) | (landed == 0)] = np.nan
    return r.astype(np.float32)

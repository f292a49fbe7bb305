"""The checker board of the calibration procedure: its corner lattice in one camera view,
and the board-from-reference homography fitted jointly from several views.

Split from ``engine.calib.procedure``: finding and labelling the board is one idea, running
the stations is another.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np

from engine.calib.homography_fit import fit_homography
from engine.errors import SacError
from engine.geometry.homography import apply_homography


def jacobian_at(H: np.ndarray, point_cr) -> np.ndarray:
    """(2, 2) d(frame)/d(src) of a homography at a point: columns per source axis."""
    p = np.asarray(point_cr, float)
    q = apply_homography(H, np.array([p, p + [1.0, 0.0], p + [0.0, 1.0]]))
    return np.column_stack([q[1] - q[0], q[2] - q[0]])


def scale_at(H: np.ndarray, point_cr) -> float:
    """Frame pixels per source pixel at a point (square root of the Jacobian's |det|)."""
    return float(np.sqrt(abs(np.linalg.det(jacobian_at(H, point_cr)))))


def board_symmetries() -> list[np.ndarray]:
    """The eight symmetries of a square lattice as 3x3 linear maps."""
    out = []
    for swap in (False, True):
        for sc in (1.0, -1.0):
            for sr in (1.0, -1.0):
                A = np.array([[0.0, 1.0], [1.0, 0.0]]) if swap else np.eye(2)
                M = np.eye(3)
                M[:2, :2] = np.diag([sc, sr]) @ A
                out.append(M)
    return out


def board_lattice(view: np.ndarray, region_rc, *, square_mm: float, min_corners: int = 36,
                  name: str = "camera", seen: list | None = None) -> tuple[np.ndarray, dict]:
    """``board_from_frame``: camera frame pixels -> board mm, from a checker seen in a region.

    The board may be larger than the view: ``cv2.findChessboardCornersSB`` finds a square
    sub-board; its corners are labelled from their positions (:func:`_lattice_labels`), so
    the result is defined up to a lattice translation and one of the lattice's symmetries.

    Returns
    -------
    (3, 3) homography, and the fit's figures (``mean_px`` etc., in board mm). The corners
    found (N, 2) in frame pixels (col, row) are appended to ``seen`` when given.
    """
    r0, c0, h, w = region_rc
    crop = np.asarray(view, np.float32)[r0:r0 + h, c0:c0 + w]
    grey = cv2.normalize(crop, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    found, corners = False, None
    # findChessboardCornersSB draws from OpenCV's thread RNG, so the corners it finds would
    # depend on what ran before (the demo board at 40 mm, view C0: 119 corners in a fresh
    # process, 88 after one other detection); seed 0 is OpenCV's initial state, so each view's
    # corners are a function of its image, and an offline replay finds what the live run did
    cv2.setRNGSeed(0)
    # CALIB_CB_LARGER finds most of a board larger than the view, quickly when it succeeds
    # (OpenCV 5 may return every other row: the labelling copes); a sub-board otherwise
    A, E, L = cv2.CALIB_CB_ACCURACY, cv2.CALIB_CB_EXHAUSTIVE, cv2.CALIB_CB_LARGER
    for flags, size in itertools.product((A | E | L, A | E, A | L), ((8, 8), (6, 6))):
        found, corners = cv2.findChessboardCornersSB(grey, size, flags=flags)
        if found:
            break
    n = 0 if corners is None or not found else len(corners)
    cam = np.asarray(corners, float).reshape(-1, 2) + [c0, r0] if n else np.empty((0, 2))
    if seen is not None:  # the corners for the operator's view, found or not
        seen.append(cam)
    if n < min_corners:
        raise SacError(f"{name}: checker board not found in region {tuple(region_rc)} "
                       f"({n} corners found, need {min_corners}); check the board and exposure")
    labels = _lattice_labels(cam - [c0, r0], name=name)
    fit = fit_homography(cam, labels * float(square_mm), ransac_px=0.2 * square_mm,
                         name=f"{name} board")
    return fit.H, {**fit.summary(), "corners": int(n)}


def _lattice_labels(points_cr: np.ndarray, *, name: str) -> np.ndarray:
    """Integer lattice coordinates (N, 2) of checker corners, from their positions only.

    The lattice steps are the dominant nearest-neighbour vectors (the detector may return
    only every other row of a larger board: a perpendicular step of two squares counts as
    two). Labels are rounded near the middle first, then outwards through a homography
    fitted to the labels so far (perspective bends the lattice away from the middle).
    """
    pts = np.asarray(points_cr, float)
    if len(pts) < 9:
        raise SacError(f"{name}: too few checker corners to label ({len(pts)})")
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    near = np.argsort(d, axis=1)[:, :4]
    vec = (pts[near] - pts[:, None]).reshape(-1, 2)
    step = float(np.median(d.min(axis=1)))
    angle = np.mod(np.arctan2(vec[:, 1], vec[:, 0]), np.pi)
    short = np.linalg.norm(vec, axis=1) < 1.3 * step
    hist = np.bincount((angle[short] / np.pi * 36).astype(int) % 36, minlength=36)
    a1 = (np.argmax(hist) + 0.5) * np.pi / 36
    u1 = np.array([np.cos(a1), np.sin(a1)])
    along = np.abs(vec @ u1) / np.linalg.norm(vec, axis=1)
    sel1 = short & (along > 0.95)
    v1 = np.median(vec[sel1] * np.sign(vec[sel1] @ u1)[:, None], axis=0)
    sel2 = along < 0.35
    if sel1.sum() < 4 or sel2.sum() < 4:
        raise SacError(f"{name}: checker corners do not form a lattice")
    n2 = np.maximum(1.0, np.round(np.linalg.norm(vec[sel2], axis=1) / step))
    u2 = np.array([-u1[1], u1[0]])
    v2 = np.median(vec[sel2] / n2[:, None] * np.sign(vec[sel2] @ u2)[:, None], axis=0)
    middle = int(np.argmin(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
    rel = pts - pts[middle]
    to_lattice = lambda q: np.linalg.solve(np.column_stack([v1, v2]), (q - pts[middle]).T).T
    radius = 3.5 * step
    labels = None
    while True:
        inside = np.linalg.norm(rel, axis=1) <= radius
        labels = np.round(to_lattice(pts[inside]))
        if len(np.unique(labels, axis=0)) != len(labels):
            raise SacError(f"{name}: checker corners could not be labelled uniquely")
        if inside.all():
            break
        if inside.sum() >= 8:
            H, _ = cv2.findHomography(pts[inside], labels, 0)
            if H is not None:
                to_lattice = lambda q, H=H: apply_homography(H, q)
        radius *= 1.6
    return labels


def corner_views(n: int) -> list[int]:
    """Indices of the corner views of a square array of ``n`` (raster order), 0 first."""
    side = int(round(np.sqrt(n)))
    if side * side != n:
        return [0, n - 1] if n > 1 else [0]
    return sorted({0, side - 1, n - side, n - 1})


def board_from_views(view, camera_regions, cam_from_prov, *, square_mm: float, name: str = "",
                     seen: dict | None = None):
    """``board_from_prov`` from the checker seen in every camera region, fitted jointly.

    Each camera labels its corners on its own (a lattice translation and symmetry apart);
    camera 0's fit predicts every other camera's labels, which are moved onto it (the
    prediction is good to far better than a square) before one fit over all corners.
    ``seen``, when given, is filled with ``{view index: (N, 2) corners found}`` for every
    view searched (for the operator's summary, ``engine.calib.detections``).
    """
    def lattice(k):
        corners = []
        try:
            return board_lattice(view, camera_regions[k], square_mm=square_mm,
                                 name=f"C{k} {name}".strip(), seen=corners)
        finally:
            if seen is not None:
                seen[k] = corners[0] if corners else np.empty((0, 2))

    H0, fig0 = lattice(0)
    first = H0 @ cam_from_prov[0]
    src, dst = [], []
    n = len(camera_regions)
    side = int(round(np.sqrt(n)))
    views = corner_views(n) + ([n // 2 + side // 2] if side * side == n and n > 4 else [])
    for k in views:  # the corners and the middle of the array span the field (detection is slow)
        region = camera_regions[k]
        try:
            Hk, _ = lattice(k)
        except SacError:
            if k == 0:
                raise
            continue  # a view the detector misses only thins the fit
        r0, c0, h, w = region
        grid = np.array([[c0 + f * w, r0 + g * h] for f in (0.2, 0.5, 0.8) for g in (0.2, 0.5, 0.8)])
        prov = apply_homography(np.linalg.inv(cam_from_prov[k]), grid)
        own = apply_homography(Hk, grid) / square_mm
        pred = apply_homography(first, prov) / square_mm
        best = None
        for D in board_symmetries():
            mapped = own @ D[:2, :2].T
            shift = np.round(np.median(pred - mapped, axis=0))
            err = np.abs(mapped + shift - pred).max()
            if best is None or err < best[0]:
                best = (err, D, shift)
        if best[0] > 0.3:
            continue
        src.append(prov)
        dst.append((own @ best[1][:2, :2].T + best[2]) * square_mm)
    fit = fit_homography(np.concatenate(src), np.concatenate(dst), ransac_px=0.1 * square_mm,
                         name=f"board over all views {name}".strip())
    return fit.H, {**fig0, "views": len(src), "joint_mean_mm": fit.mean_error_px}

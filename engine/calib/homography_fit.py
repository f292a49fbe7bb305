"""Robust homographies from point correspondences, with the checks that make them safe.

``cv2.findHomography`` with RANSAC finds the inliers, a least-squares + Levenberg-Marquardt
pass over the inliers refines them. A fit is refused (``SacError`` with the reason) when it
cannot be trusted: too few points, (nearly) collinear points, an ill-conditioned or near-
singular matrix, too few inliers, or a horizon (w = 0) crossing the data, which would fold the
image. Mirrored mappings (negative Jacobian determinant, e.g. a device seen in a mirror) are
legitimate: the orientation is reported with ``engine.geometry.homography.orientation_sign``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.errors import SacError
from engine.geometry.homography import apply_homography, normalized, orientation_sign


@dataclass(frozen=True)
class HomographyFit:
    """A fitted homography ``dst_from_src`` and its figures.

    Attributes
    ----------
    H : (3, 3) float64, normalised so H[2, 2] = 1 (or unit norm).
    inliers : (N,) bool over the input points.
    mean_error_px, rms_error_px, max_error_px : reprojection error |H src - dst| over the
        inliers, in dst pixels.
    orientation : +1 if the mapping keeps handedness, -1 if mirrored.
    condition : condition number of H in Hartley-normalised coordinates.
    """

    H: np.ndarray
    inliers: np.ndarray
    mean_error_px: float
    rms_error_px: float
    max_error_px: float
    orientation: int
    condition: float

    @property
    def inlier_count(self) -> int:
        return int(self.inliers.sum())

    @property
    def inlier_fraction(self) -> float:
        return float(self.inliers.mean())

    def summary(self) -> dict:
        """JSON-ready figures (for ``Calibration.errors``)."""
        return {"mean_px": self.mean_error_px, "rms_px": self.rms_error_px,
                "max_px": self.max_error_px, "inliers": self.inlier_count,
                "points": int(self.inliers.size), "orientation": self.orientation,
                "condition": self.condition}


def _hartley(points: np.ndarray) -> np.ndarray:
    """Similarity moving ``points`` (N, 2) to zero mean and mean distance sqrt(2)."""
    mean = points.mean(axis=0)
    spread = np.sqrt(((points - mean) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / max(spread, 1e-300)
    return np.array([[s, 0.0, -s * mean[0]], [0.0, s, -s * mean[1]], [0.0, 0.0, 1.0]])


def collinearity(points_cr: np.ndarray) -> float:
    """Ratio of the smaller to the larger spread of points (N, 2): 0 for points on a line."""
    pts = np.asarray(points_cr, float)
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return float(sv[1] / sv[0]) if sv[0] > 0 else 0.0


def reprojection_errors(H: np.ndarray, src_cr: np.ndarray, dst_cr: np.ndarray) -> np.ndarray:
    """|H src - dst| per point, (N,) float64, in dst pixels."""
    return np.linalg.norm(apply_homography(H, src_cr) - np.asarray(dst_cr, float), axis=-1)


def normalized_condition(H: np.ndarray, src_cr: np.ndarray, dst_cr: np.ndarray) -> float:
    """Condition number of ``H`` once both point sets are Hartley-normalised.

    A well-posed plane-to-plane map is close to a similarity there (condition ~1-100); a
    mapping that squashes the data towards a line or point has a huge one.
    """
    Hn = _hartley(np.asarray(dst_cr, float)) @ np.asarray(H, float) @ np.linalg.inv(
        _hartley(np.asarray(src_cr, float)))
    return float(np.linalg.cond(Hn))


def fit_homography(src_cr, dst_cr, *, ransac_px: float = 2.0, min_points: int = 6,
                   min_inlier_fraction: float = 0.3, max_condition: float = 1e6,
                   min_collinearity: float = 1e-3, max_iters: int = 5000,
                   confidence: float = 0.999, name: str = "homography") -> HomographyFit:
    """Robust homography ``dst_from_src`` from correspondences.

    Parameters
    ----------
    src_cr, dst_cr : (N, 2) float, matching points in (col, row).
    ransac_px : RANSAC inlier threshold, dst pixels.
    min_points : fewest correspondences accepted (4 is the algebraic minimum; more are
        needed for RANSAC to mean anything).
    min_inlier_fraction : refuse fits that explain fewer points than this.
    max_condition : refuse if the Hartley-normalised matrix is worse conditioned.
    min_collinearity : refuse if either point set's spread ratio is below this.
    name : what is being fitted (a device name), for error messages.

    Returns
    -------
    HomographyFit
    """
    src = np.asarray(src_cr, np.float64)
    dst = np.asarray(dst_cr, np.float64)
    if src.ndim != 2 or src.shape[1:] != (2,) or src.shape != dst.shape:
        raise SacError(f"{name}: expected matching (N, 2) point arrays, got {src.shape} and {dst.shape}")
    finite = np.isfinite(src).all(axis=1) & np.isfinite(dst).all(axis=1)
    src, dst = src[finite], dst[finite]
    if len(src) < max(4, min_points):
        raise SacError(f"{name}: refused, too few points ({len(src)}; need at least "
                       f"{max(4, min_points)})")
    for label, pts in (("source", src), ("destination", dst)):
        ratio = collinearity(pts)
        if ratio < min_collinearity:
            raise SacError(f"{name}: refused, the {label} points are (nearly) collinear "
                           f"(spread ratio {ratio:.1e} < {min_collinearity:g})")
    H, mask = cv2.findHomography(src, dst, cv2.RANSAC, float(ransac_px), maxIters=int(max_iters),
                                 confidence=float(confidence))
    if H is None:
        raise SacError(f"{name}: refused, RANSAC found no consistent homography in {len(src)} points")
    inliers = mask.ravel().astype(bool)
    if inliers.sum() >= 4:
        # least squares + Levenberg-Marquardt on the inliers only
        refined, _ = cv2.findHomography(src[inliers], dst[inliers], 0)
        if refined is not None:
            H = refined
        err = reprojection_errors(H, src, dst)
        inliers = err <= ransac_px
    n_in = int(inliers.sum())
    if n_in < max(4, min_points) or n_in < min_inlier_fraction * len(src):
        raise SacError(f"{name}: refused, only {n_in} of {len(src)} points fit within "
                       f"{ransac_px:g} px (need {min_inlier_fraction:.0%})")
    H = normalized(H)
    if not np.all(np.isfinite(H)):
        raise SacError(f"{name}: refused, the fitted homography is not finite")
    s_in, d_in = src[inliers], dst[inliers]
    cond = normalized_condition(H, s_in, d_in)
    if not np.isfinite(cond) or cond > max_condition:
        raise SacError(f"{name}: refused, ill-conditioned / near-singular homography "
                       f"(normalised condition number {cond:.1e} > {max_condition:.0e})")
    # the horizon (w = 0) must not cross the data, or the map folds the image over itself
    w = s_in @ H[2, :2] + H[2, 2]
    if np.any(w <= 0) and np.any(w >= 0):
        raise SacError(f"{name}: refused, the homography's horizon crosses the points "
                       f"(it would fold the image)")
    err = reprojection_errors(H, s_in, d_in)
    full = np.zeros(len(finite), bool)
    full[np.flatnonzero(finite)[inliers]] = True
    return HomographyFit(H=H, inliers=full, mean_error_px=float(err.mean()),
                         rms_error_px=float(np.sqrt((err ** 2).mean())),
                         max_error_px=float(err.max()),
                         orientation=orientation_sign(H, tuple(s_in.mean(axis=0))),
                         condition=cond)

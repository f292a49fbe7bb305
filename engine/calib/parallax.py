"""Plane + parallax calibration (Vaish, Wilburn, Joshi, Levoy, CVPR 2004).

With every device's centre on a plane parallel to the reference plane, at distance ``Z``
from it, a target point at depth ``d`` in front of the reference plane, above reference
pixel ``x``, is seen by device ``k`` (after its reference homography) at

    y_k = x + mu (x - c_k),    mu = d / (Z - d),

so relative to the reference viewpoint ``c_ref`` (the mean of the reference devices) the
displacement is ``delta_k = -mu (c_k - c_ref)`` (``engine.calib.structure``). Over several
depths the displacements form a rank-1 matrix ``mu_j * v_k``; its factors give the aperture
offsets ``c_k - c_ref`` up to a scale that the known depths fix. With one depth ``Z`` must be
given (or the target's own grid used, see :func:`fit_plane_parallax`); with two or more
distinct depths it is determined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import SacError
from engine.geometry.homography import apply_homography


@dataclass(frozen=True)
class ParallaxFit:
    """Result of a plane + parallax fit.

    Attributes
    ----------
    offsets_px : (K, 2) float, ``c_k - c_ref`` in reference pixels (col, row).
    focal_distance_mm : Z, aperture plane to reference plane.
    mu : (J,) relative depth of each target position.
    residual_px : rms of the displacements not explained by the rank-1 model.
    rank1_ratio : second / first singular value of the displacement matrix (0 = ideal).
    aperture_ref_px : (K, 2) absolute ``c_k`` when the target's own grid fixed ``c_ref``
        (else ``offsets_px`` plus the reference-grid centre).
    """

    offsets_px: np.ndarray
    focal_distance_mm: float
    mu: np.ndarray
    residual_px: float
    rank1_ratio: float
    aperture_ref_px: np.ndarray


def _rank1(disp: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Factor (J, K, 2) displacements as u_j * v_k; returns u (J,), v (K, 2), residual, ratio."""
    J, K, _ = disp.shape
    M = disp.reshape(J, 2 * K)
    U, S, Vt = np.linalg.svd(M, full_matrices=False)
    if S[0] <= 0:
        raise SacError("plane + parallax: the target shows no parallax at any depth "
                       "(are the depths non-zero and the devices apart?)")
    u = U[:, 0] * S[0]
    v = Vt[0].reshape(K, 2)
    resid = M - np.outer(u, Vt[0])
    ratio = float(S[1] / S[0]) if len(S) > 1 else 0.0
    return u, v, float(np.sqrt((resid ** 2).mean())), ratio


def parallax_from_displacements(displacements_px, depths_mm, *, focal_distance_mm: float | None = None
                                ) -> ParallaxFit:
    """Aperture offsets and focal distance from measured displacements.

    Parameters
    ----------
    displacements_px : (J, K, 2) displacement of the target as seen by device ``k`` at depth
        ``j``, relative to the reference viewpoint, in reference pixels (col, row).
    depths_mm : (J,) target depths in front of the reference plane (non-zero).
    focal_distance_mm : Z if known; required with a single depth.

    Returns
    -------
    ParallaxFit (``aperture_ref_px`` = offsets, ``c_ref`` being unknown here).
    """
    disp = np.asarray(displacements_px, float)
    depths = np.asarray(depths_mm, float).ravel()
    if disp.ndim != 3 or disp.shape[2] != 2 or disp.shape[0] != len(depths):
        raise SacError(f"displacements_px must be (depths, devices, 2) with one row per depth; got "
                       f"{disp.shape} for {len(depths)} depths")
    if np.any(depths == 0):
        raise SacError("depths_mm: a target on the reference plane shows no parallax; use non-zero depths")
    u, v, resid, ratio = _rank1(disp)
    if np.dot(u, np.sign(depths)) < 0:  # mu_j has the sign of d_j (for d_j < Z)
        u, v = -u, -v
    if focal_distance_mm is None:
        if len(np.unique(depths)) < 2:
            raise SacError("plane + parallax: with a single target depth the focal distance is "
                           "undetermined; give focal_distance_mm or a second depth")
        # mu_j = a u_j and mu_j = d_j / (Z - d_j)  =>  1/u_j = (a Z) / d_j - a : linear in (aZ, a)
        A = np.column_stack([1.0 / depths, -np.ones_like(depths)])
        (aZ, a), *_ = np.linalg.lstsq(A, 1.0 / u, rcond=None)
        if not a > 0 or not np.isfinite(aZ / a):
            raise SacError("plane + parallax: the displacements do not scale with depth as a "
                           "plane of devices would (check the depths' signs and order)")
        Z = float(aZ / a)
    else:
        Z = float(focal_distance_mm)
    if np.any(depths >= Z):
        raise SacError(f"depths_mm must be less than the focal distance {Z:.1f} mm")
    mu = depths / (Z - depths)
    scale = float(np.dot(mu, u) / np.dot(u, u))  # mu ~ scale * u
    offsets = -v / scale  # delta_jk = u_j v_k = mu_j v_k / scale = -mu_j (c_k - c_ref)
    return ParallaxFit(offsets_px=offsets, focal_distance_mm=Z, mu=mu, residual_px=resid,
                       rank1_ratio=ratio, aperture_ref_px=offsets.copy())


def views_of_target(ref_from_frame, frame_from_target, points_cr) -> np.ndarray:
    """Where each device sees target points, in reference pixels.

    Parameters
    ----------
    ref_from_frame : (K, 3, 3) each device's reference homography, inverted (frame -> ref).
    frame_from_target : (J, K, 3, 3) target grid -> device frame, per depth and device.
    points_cr : (P, 2) target grid points (the reference grid of the shifted plane).

    Returns
    -------
    (J, K, P, 2) reference-pixel positions.
    """
    G = np.asarray(ref_from_frame, float)
    F = np.asarray(frame_from_target, float)
    pts = np.asarray(points_cr, float)
    return np.array([[apply_homography(G[k] @ F[j, k], pts) for k in range(G.shape[0])]
                     for j in range(F.shape[0])])


def fit_plane_parallax(frame_from_ref, frame_from_target, depths_mm, *, points_cr,
                       reference: list[int] | None = None, focal_distance_mm: float | None = None,
                       target_on_ref_grid: bool = True) -> ParallaxFit:
    """Plane + parallax from homographies at the reference plane and at further depths.

    Parameters
    ----------
    frame_from_ref : (K, 3, 3) every device's reference homography.
    frame_from_target : (J, K, 3, 3) every device's homography of the target at depth ``j``.
    depths_mm : (J,) depths of the target in front of the reference plane.
    points_cr : (P, 2) target points to evaluate the maps at (spread over the field).
    reference : indices of the devices whose mean position is ``c_ref`` (the projectors);
        default all.
    target_on_ref_grid : the target's coordinates are those of the reference grid moved
        along the plane normal (a board of known pixel pitch placed parallel). Then the
        displacement of the reference viewpoint itself is known, which fixes ``c_ref``, and
        the view's scale ``1 + mu`` gives ``Z`` even from a single depth.

    Returns
    -------
    ParallaxFit with absolute ``aperture_ref_px`` when ``target_on_ref_grid``.
    """
    H0 = np.asarray(frame_from_ref, float)
    K = H0.shape[0]
    ref = list(range(K)) if reference is None else list(reference)
    views = views_of_target(np.linalg.inv(H0), frame_from_target, points_cr)  # (J, K, P, 2)
    ref_view = views[:, ref].mean(axis=1, keepdims=True)
    disp = views - ref_view  # constant over points in the model: average it
    spread = float(np.sqrt(((disp - disp.mean(axis=2, keepdims=True)) ** 2).sum(-1).mean()))
    if target_on_ref_grid and focal_distance_mm is None:
        # the reference view of the target is scaled by (1 + mu) about c_ref: each depth
        # gives Z = d (1 + mu) / mu directly, far better conditioned than the curvature of
        # mu(d) that the displacements alone offer when d << Z
        pts = np.asarray(points_cr, float)
        centred = pts - pts.mean(axis=0)
        y = ref_view[:, 0] - ref_view[:, 0].mean(axis=1, keepdims=True)
        one_plus_mu = (y * centred[None]).sum(axis=(1, 2)) / (centred ** 2).sum()
        mu_scale = one_plus_mu - 1.0
        d = np.asarray(depths_mm, float)
        if np.any(np.abs(mu_scale) < 1e-12):
            raise SacError("plane + parallax: the target shows no change of scale with depth")
        focal_distance_mm = float(np.mean(d * one_plus_mu / mu_scale))
    fit = parallax_from_displacements(disp.mean(axis=2), depths_mm,
                                      focal_distance_mm=focal_distance_mm)
    aperture = fit.offsets_px
    if target_on_ref_grid:
        # y_ref = (1 + mu) x - mu c_ref  =>  c_ref = ((1 + mu) x - y_ref) / mu, per depth
        pts = np.asarray(points_cr, float)
        mu = fit.mu[:, None, None]
        c_ref = (((1.0 + mu) * pts[None] - ref_view[:, 0]) / mu).mean(axis=(0, 1))
        aperture = fit.offsets_px + c_ref
    return ParallaxFit(fit.offsets_px, fit.focal_distance_mm, fit.mu,
                       float(np.hypot(fit.residual_px, spread)), fit.rank1_ratio, aperture)

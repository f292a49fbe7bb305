"""Per-device centres (lateral foot point and height) from the views of a plane at several depths.

Plane + parallax with every centre on one aperture plane (``engine.calib.parallax``) only needs
each device's displacement. When the centres sit at different heights (a curved or tilted
mirror array), device ``k`` sees a point of the plane at depth ``d`` on the reference plane at
``x_k = c_k + s_k (X - c_k)`` with ``s_k = h_k / (h_k - d)`` (the math note, "When the devices
are not on one plane"), so the map from projector 0's view ``x_0`` to device ``k``'s is the
homology

    x_k = (s_k / s_0) (x_0 - c_0) + (1 - s_k) c_k + s_k c_0

whose scale ``s_k / s_0`` carries the heights. It is measured densely: projector 0's Gray code
decoded by every camera at each depth (thousands of correspondences summarised by the fitted
homographies) is compared, through the reference homographies, with where each camera sees
the reference plane. All centres are fitted jointly by least squares over every camera, depth
and a grid of reference points.

Two things in the measurement are not geometry and would otherwise be read as heights:

- the reference homographies carry a common registration error (the board's fit); its
  projective part turns every homology into a non-affine map, so it is fitted alongside (two
  perspective terms about the grid centre) and left out of the result;
- the decoded maps of cameras far from projector 0 carry a small systematic scale error at the
  further depths. Fitted heights of a flat rig (the demo bench, every height 1200 mm) scatter
  with a standard deviation of about 7 mm from it. The spread of the fitted heights is
  therefore shrunk towards their mean by ``1 - sigma^2 / var`` (an empirical-Bayes factor,
  ``sigma = height_noise_mm``): a flat rig keeps one aperture plane, a curved one (spread
  25 mm) keeps most of its shape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import SacError
from engine.geometry.homography import apply_homography


@dataclass(frozen=True)
class CentreFit:
    """Fitted device centres.

    Attributes
    ----------
    centres_px : (K, 3) (col, row, height) in reference pixels, after shrinking the heights.
    raw_heights_px : (K,) the heights before shrinking.
    shrink : the factor applied to the heights' spread (0: one aperture plane).
    rms_px : rms residual of the fit in reference pixels (before shrinking).
    perspective : (2,) the fitted perspective terms of the reference registration.
    """

    centres_px: np.ndarray
    raw_heights_px: np.ndarray
    shrink: float
    rms_px: float
    perspective: np.ndarray

    @property
    def flat(self) -> bool:
        return self.shrink <= 0.0


def _perspective(p, x, centre, *, inverse=False):
    """x -> y / (1 + p . y) about ``centre`` (or its inverse): a homography's projective part."""
    y = x - centre
    w = 1.0 - y @ p if inverse else 1.0 + y @ p
    return y / w[:, None] + centre


def homology_views(centres_px, device, depth_px, x0, *, perspective=(0.0, 0.0), centre_cr=(0.0, 0.0),
                   reference: int = 0) -> np.ndarray:
    """Where devices see the points that device ``reference`` sees at ``x0`` (N, 2).

    ``device`` (N,) indices, ``depth_px`` (N,) plane depths, both per point; ``perspective``
    the registration's projective terms (see the module docstring).
    """
    C = np.asarray(centres_px, float)
    p = np.asarray(perspective, float)
    ctr = np.asarray(centre_cr, float)
    c, h = C[:, :2], C[:, 2]
    sk = h[device] / (h[device] - depth_px)
    s0 = h[reference] / (h[reference] - depth_px)
    xe = _perspective(p, np.asarray(x0, float), ctr)
    xk = (sk / s0)[:, None] * (xe - c[reference]) + (1.0 - sk)[:, None] * c[device] + sk[:, None] * c[reference]
    return _perspective(p, xk, ctr, inverse=True)


def _solve(residual, theta0, scales, *, iterations=40):
    """Levenberg-Marquardt on ``residual(theta)`` with a forward-difference Jacobian."""
    th = np.asarray(theta0, float).copy()
    r = residual(th)
    cost, lam = float(r @ r), 1e-3
    for _ in range(iterations):
        J = np.empty((len(r), len(th)))
        for i, step in enumerate(scales):
            e = np.zeros_like(th)
            e[i] = step
            J[:, i] = (residual(th + e) - r) / step
        A, g = J.T @ J, J.T @ r
        while True:
            delta = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), -g)
            r2 = residual(th + delta)
            c2 = float(r2 @ r2)
            if c2 < cost:
                th, r, cost, lam = th + delta, r2, c2, lam / 3.0
                break
            lam *= 10.0
            if lam > 1e12:
                return th
        if np.all(np.abs(delta) < 1e-3 * np.asarray(scales)):
            break
    return th


def fit_centres(device, depth_px, x0, xk, *, init_cr, height_px: float, centre_cr,
                height_noise_px: float, height_prior_px: float | None = None) -> CentreFit:
    """Fit every device's centre to measured views (see the module docstring).

    Parameters
    ----------
    device, depth_px : (N,) device index and plane depth (reference px) of each point.
    x0, xk : (N, 2) where device 0 and device ``device`` see the same plane point (ref px).
    init_cr : (K, 2) starting foot points (the translation-only fit's aperture positions).
    height_px : starting (and prior mean) height, the translation-only focal distance.
    centre_cr : the reference grid's centre (the perspective terms' origin).
    height_noise_px : sigma of the heights' shrinkage.
    height_prior_px : sigma of the prior on the mean height (default: 5 % of ``height_px``, a
        loose hold: the board's scale, which ``height_px`` comes from, is good to ~1e-3, i.e.
        2-3 % of the height at 40 mm; the shifts' growth with depth fixes it better on the
        curved rig, 12 mm instead of 24 mm off).
    """
    init = np.asarray(init_cr, float)
    K = len(init)
    device = np.asarray(device, int)
    depth_px = np.asarray(depth_px, float)
    x0, xk = np.asarray(x0, float), np.asarray(xk, float)
    if len(np.unique(depth_px)) < 1 or not np.all(np.isfinite(x0)) or not np.all(np.isfinite(xk)):
        raise SacError("device heights: the views at the further depths are not finite")
    sigma_h = height_prior_px or 0.05 * height_px
    mean_c = init.mean(axis=0)

    def unpack(th, heights=None):
        C = np.column_stack([th[:2 * K].reshape(K, 2), th[2 * K:3 * K] if heights is None else heights])
        return C, th[-2:] * 1e-6

    def residual(th, heights=None):
        C, p = unpack(th, heights)
        pred = homology_views(C, device, depth_px, x0, perspective=p, centre_cr=centre_cr)
        # gauges: the lateral position of a flat rig and the common height are (nearly) free
        prior = [(C[:, :2].mean(axis=0) - mean_c) / 1000.0, [(C[:, 2].mean() - height_px) / sigma_h]]
        return np.concatenate([(pred - xk).ravel(), *prior])

    th0 = np.concatenate([init.ravel(), np.full(K, float(height_px)), np.zeros(2)])
    scales = np.concatenate([np.full(2 * K, 1e-3), np.full(K, 1e-2), np.full(2, 1e-3)])
    th = _solve(residual, th0, scales)
    C, p = unpack(th)
    rms = float(np.sqrt(((homology_views(C, device, depth_px, x0, perspective=p, centre_cr=centre_cr)
                          - xk) ** 2).sum(-1).mean()))
    raw = C[:, 2].copy()
    var = float(raw.var())
    shrink = max(0.0, 1.0 - height_noise_px ** 2 / var) if var > 0 else 0.0
    heights = raw.mean() + shrink * (raw - raw.mean())
    if shrink < 1.0:  # the foot points again, with the heights held at their shrunk values
        keep = np.concatenate([th[:2 * K], th[-2:]])

        def with_heights(t):
            return residual(np.concatenate([t[:2 * K], heights, t[-2:]]))

        keep = _solve(with_heights, keep, np.concatenate([np.full(2 * K, 1e-3), np.full(2, 1e-3)]))
        th = np.concatenate([keep[:2 * K], heights, keep[-2:]])
        C, p = unpack(th)
    return CentreFit(C, raw, float(shrink), rms, p)


def views_for_centres(frame_from_ref, frame_from_p0_at, ref_from_p0, depths_px, *, ref_shape_rc,
                      step_px: float = 32.0):
    """The data of :func:`fit_centres` from the calibration's homographies.

    Parameters
    ----------
    frame_from_ref : (K, 3, 3) every camera's reference homography.
    frame_from_p0_at : (J, K, 3, 3) camera frame from projector 0's frame, with the screen at
        each further depth (its Gray code decoded by every camera).
    ref_from_p0 : (3, 3) projector 0's frame -> reference pixels (at the reference plane).
    depths_px : (J,) the further depths in reference pixels.

    Returns
    -------
    (device, depth_px, x0, xk) over a grid of reference points each camera sees.
    """
    rows, cols = ref_shape_rc
    g = np.stack(np.meshgrid(np.arange(0.0, cols, step_px), np.arange(0.0, rows, step_px)), -1).reshape(-1, 2)
    dev, dep, x0s, xks = [], [], [], []
    for j, d in enumerate(depths_px):
        for k, H in enumerate(frame_from_ref):
            q = apply_homography(H, g)
            x0 = apply_homography(ref_from_p0 @ np.linalg.inv(frame_from_p0_at[j][k]), q)
            dev.append(np.full(len(g), k))
            dep.append(np.full(len(g), float(d)))
            x0s.append(x0)
            xks.append(g)
    return np.concatenate(dev), np.concatenate(dep), np.concatenate(x0s), np.concatenate(xks)

"""Predicted depth response of the confocal estimators (the note's "hot spot").

A point B at depth ``d`` in front of the reference plane, seen by camera ``i`` at reference
position ``x``, is lit by projector ``j`` through the reference point ``x + D_ij`` with
``D_ij = shift_j - shift_i = -mu (c_j - c_i)`` (plane + parallax, ``mu = d / (Z - d)``). It
is extracted with ``x``'s tile, so projector ``j`` contributes to the confocal signal only when
``x + D_ij`` falls in that same tile. For square tiles of ``tile_px`` aligned with the
reference axes and ``x`` uniform inside its tile, that happens with probability
``prod_axes max(0, 1 - |D_ij| / tile_px)``; the response ``q(d)`` is the mean over projectors.

``D_ij`` is taken from the exact plane-induced maps, at the reference grid's centre:
``D_ij = A_j(F)^-1 A_j(F + d) A_i(F + d)^-1 A_i(F) x - x`` with ``A_k(D)`` device k's map of
the plane at depth D (``engine.geometry.plane_induced``), so it holds for devices off one
aperture plane (``VirtualDevice.height_mm``) too. On a flat rig it is the plane + parallax
shift above in the focal plane's own pixels: ``-mu (c_j - c_i) Z / (Z - F)`` with
``mu = d / (Z - F - d)`` for a focal plane F in front of the reference plane.

Both the normalised estimator (``(1 - f) W q``) and the differential one (``W q``) scale with
``q``; for a coaxial camera the estimators remove the coaxial projector's share, so it is left
out of the mean. A cross-section of a surface therefore shows a band whose full width at half
maximum is where ``q`` falls to 1/2 on both sides of the focal plane.
"""

from __future__ import annotations

import numpy as np

from engine.calib.structure import Calibration
from engine.errors import SacError


def depth_response(calibration: Calibration, depth_mm, *, tile_px: float, camera: int = 0,
                   margin_px: float = 0.0, focal_depth_mm: float = 0.0) -> np.ndarray:
    """q(d): relative confocal response of camera ``camera`` to a surface at ``depth_mm``.

    Parameters
    ----------
    depth_mm : scalar or (K,) depths in front of the focal plane (negative: behind it).
    tile_px : tile width in reference pixels.
    margin_px : the extraction margin: x is uniform over the tile shrunk by it on each side,
        while projector j's ray must land anywhere in the (whole, lit) tile.
    focal_depth_mm : where the focal plane is, in front of the reference plane.

    Returns
    -------
    float64 array shaped like ``depth_mm``; 1 on the focal plane, falling with |depth|.
    """
    if not tile_px > 0:
        raise SacError(f"tile_px={tile_px} must be positive")
    if not 0 <= margin_px < tile_px / 2:
        raise SacError(f"margin_px={margin_px} must be in [0, tile_px / 2)")
    if not 0 <= camera < len(calibration.cameras):
        raise SacError(f"camera {camera} is not one of the {len(calibration.cameras)} cameras")
    cam = calibration.cameras[camera]
    projectors = [p for j, p in enumerate(calibration.projectors) if j != cam.coaxial_with]
    depths = np.atleast_1d(np.asarray(depth_mm, float))
    z = calibration.focal_distance_mm - float(focal_depth_mm)
    if np.any(depths >= z):
        raise SacError(f"depths must lie in front of the devices (< {z:.1f} mm from the focal plane)")
    delta = _exact_offsets(calibration, cam, projectors, depths, float(focal_depth_mm))
    # x uniform on [m, w - m); x + delta must stay in [0, w): the overlap of two intervals.
    w, m = float(tile_px), float(margin_px)
    inside = np.minimum(w - m, w - delta) - np.maximum(m, -delta)
    overlap = (np.clip(inside, 0.0, None) / (w - 2 * m)).prod(axis=-1)
    q = overlap.mean(axis=-1)
    return q.reshape(np.shape(depth_mm))


def _exact_offsets(calibration: Calibration, cam, projectors, depths, focal_mm: float) -> np.ndarray:
    """(K, M', 2) D_ij at the reference grid's centre from the exact plane-induced maps."""
    from engine.geometry.plane_induced import FocalPlane, ref_from_plane_view

    c_ref = np.mean([calibration.center_px(p) for p in calibration.projectors], axis=0)
    rows, cols = calibration.ref_shape_rc
    x = np.array([(cols - 1) / 2.0, (rows - 1) / 2.0, 1.0])

    def maps(depth_mm: float):
        n, e = FocalPlane(depth_mm).plane_px(ref_px_mm=calibration.ref_px_mm,
                                             ref_shape_rc=calibration.ref_shape_rc)
        return (ref_from_plane_view(calibration.center_px(cam), c_ref, n, e),
                [ref_from_plane_view(calibration.center_px(p), c_ref, n, e) for p in projectors])

    cam_f, proj_f = maps(focal_mm)
    out = np.empty((len(depths), len(projectors), 2))
    for k, d in enumerate(depths):
        cam_d, proj_d = maps(focal_mm + float(d))
        u = np.linalg.solve(cam_d, cam_f @ x)
        for j, (pf, pd) in enumerate(zip(proj_f, proj_d)):
            y = np.linalg.solve(pf, pd @ u)
            out[k, j] = y[:2] / y[2] - x[:2]
    return out


def multispot_spacing_tiles(calibration: Calibration, *, tile_px: float, depth_range_mm,
                            focal_depth_mm: float = 0.0, cameras=None, samples: int = 41) -> int:
    """The smallest multispot lattice pitch s (tiles) that keeps spots apart over the rig and
    the depth range: a point anywhere in ``depth_range_mm`` (lo, hi) from the focal plane, seen
    by any of ``cameras`` (indices; default all), is lit by every projector through its own
    spot's row and column neighbours only, never through another lit spot
    (``|D_ij| < (s - 1) tile_px`` on both axes).
    """
    lo, hi = (float(v) for v in depth_range_mm)
    if not hi > lo:
        raise SacError(f"depth_range_mm {depth_range_mm}: expected (lo, hi) with lo < hi")
    depths = np.linspace(lo, hi, int(samples))
    depths = depths[depths != 0.0]
    reach = 0.0
    chosen = range(len(calibration.cameras)) if cameras is None else cameras
    for k in chosen:
        cam = calibration.cameras[int(k)]
        projectors = [p for j, p in enumerate(calibration.projectors) if j != cam.coaxial_with]
        delta = _exact_offsets(calibration, cam, projectors, depths, float(focal_depth_mm))
        reach = max(reach, float(np.abs(delta).max()))
    return int(np.floor(reach / float(tile_px))) + 2


def _half_crossing(calibration, *, tile_px, camera, sign, step_mm) -> float:
    """Depth on one side (sign +1 towards the devices, -1 behind) where q falls to 1/2."""
    limit = calibration.focal_distance_mm
    d_prev, d = 0.0, step_mm
    while d < (0.999 * limit if sign > 0 else 50.0 * limit):
        q = float(depth_response(calibration, sign * d, tile_px=tile_px, camera=camera))
        if q <= 0.5:
            lo, hi = d_prev, d  # bracketed: bisect
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if float(depth_response(calibration, sign * mid, tile_px=tile_px, camera=camera)) > 0.5:
                    lo = mid
                else:
                    hi = mid
            return sign * 0.5 * (lo + hi)
        d_prev, d = d, d * 1.25
    raise SacError("the depth response never falls to 1/2: the aperture is too small for "
                   f"tiles of {tile_px} px")


def band_half_maximum_mm(calibration: Calibration, *, tile_px: float, camera: int = 0
                         ) -> tuple[float, float]:
    """(behind, in front) depths in mm where the response falls to half; FWHM = front - behind."""
    step = calibration.focal_distance_mm * 1e-4
    return (_half_crossing(calibration, tile_px=tile_px, camera=camera, sign=-1, step_mm=step),
            _half_crossing(calibration, tile_px=tile_px, camera=camera, sign=+1, step_mm=step))

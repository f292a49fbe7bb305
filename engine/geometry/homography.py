"""Plane-induced homographies and small helpers for 3x3 projective maps."""

from __future__ import annotations

import numpy as np

from engine.geometry.pinhole import PinholeDevice


def apply_homography(H: np.ndarray, points_cr: np.ndarray) -> np.ndarray:
    """Map points ``(..., 2)`` in (col, row) through the homography ``H`` (3x3)."""
    pts = np.asarray(points_cr, float)
    homog = np.concatenate([pts, np.ones(pts.shape[:-1] + (1,))], axis=-1) @ np.asarray(H, float).T
    return homog[..., :2] / homog[..., 2:3]


def translation(d_col: float, d_row: float) -> np.ndarray:
    """Homography of a pure translation by (d_col, d_row) pixels."""
    return np.array([[1.0, 0.0, d_col], [0.0, 1.0, d_row], [0.0, 0.0, 1.0]])


def normalized(H: np.ndarray) -> np.ndarray:
    """Scale a homography so that its bottom-right entry is 1 (or its norm is 1 if that is 0)."""
    H = np.asarray(H, float)
    scale = H[2, 2] if abs(H[2, 2]) > 1e-12 else np.linalg.norm(H)
    return H / scale


def orientation_sign(H: np.ndarray, point_cr=(0.0, 0.0)) -> int:
    """+1 if ``H`` preserves the handedness of the image around ``point_cr``, -1 if it flips it.

    The sign of the Jacobian determinant is the meaningful quantity: ``det(H)`` alone changes
    sign with the arbitrary overall scale of a homography, so it is evaluated with the scale
    fixed by requiring a positive homogeneous coordinate at ``point_cr``.
    """
    H = np.asarray(H, float)
    w = H[2, 0] * point_cr[0] + H[2, 1] * point_cr[1] + H[2, 2]
    return int(np.sign(np.linalg.det(H) * np.sign(w) ** 3)) or 1


def device_from_plane(device: PinholeDevice, *, origin_mm, col_axis_mm, row_axis_mm) -> np.ndarray:
    """Homography from plane coordinates to device pixels.

    A plane point with coordinates (col, row) is the world point
    ``origin_mm + col * col_axis_mm + row * row_axis_mm`` (the axes carry the pixel size).
    Works for mirrored devices: the sign of the determinant then flips.
    """
    basis = np.column_stack([np.asarray(col_axis_mm, float), np.asarray(row_axis_mm, float),
                             np.asarray(origin_mm, float)])
    H = device.K @ (device.R @ basis + np.column_stack([np.zeros(3), np.zeros(3), device.t]))
    return normalized(H)

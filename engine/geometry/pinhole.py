"""Pinhole devices: intrinsics, pose (possibly a reflection) and image size."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def intrinsics_from_fov(*, size_rc: tuple[int, int], fov_deg: float, axis: str = "cols") -> np.ndarray:
    """Intrinsic matrix of a centred pinhole with square pixels.

    Parameters
    ----------
    size_rc : (rows, cols)
    fov_deg : full field of view along ``axis`` ("cols" = horizontal, "rows" = vertical).
    """
    rows, cols = size_rc
    extent = cols if axis == "cols" else rows
    focal_px = 0.5 * extent / np.tan(np.deg2rad(fov_deg) / 2.0)
    return np.array([[focal_px, 0.0, (cols - 1) / 2.0],
                     [0.0, focal_px, (rows - 1) / 2.0],
                     [0.0, 0.0, 1.0]])


def look_at(*, eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, -1.0, 0.0)) -> np.ndarray:
    """Rotation ``device_from_world`` of a device at ``eye`` looking at ``target``.

    ``up`` is the world direction that should appear towards smaller row numbers.
    """
    eye = np.asarray(eye, float)
    forward = np.asarray(target, float) - eye
    forward /= np.linalg.norm(forward)
    down = -np.asarray(up, float)
    right = np.cross(down, forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward])


@dataclass(frozen=True)
class PinholeDevice:
    """A pinhole projector or camera.

    Attributes
    ----------
    K : (3, 3) float
        Intrinsics mapping device coordinates to pixels ``(col, row, 1)``.
    R : (3, 3) float
        Rotation part of ``device_from_world``; ``det(R) = -1`` for a mirrored device.
    t : (3,) float
        Translation part of ``device_from_world``, in mm.
    size_rc : (rows, cols)
        The full image size of the device in pixels.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    size_rc: tuple[int, int]
    name: str = field(default="")

    @staticmethod
    def at(*, K, R, center_mm, size_rc, name: str = "") -> "PinholeDevice":
        R = np.asarray(R, float)
        center = np.asarray(center_mm, float)
        return PinholeDevice(np.asarray(K, float), R, -R @ center, tuple(int(v) for v in size_rc), name)

    @property
    def center_mm(self) -> np.ndarray:
        """Optical centre in world coordinates."""
        return -self.R.T @ self.t

    @property
    def is_mirrored(self) -> bool:
        return bool(np.linalg.det(self.R) < 0)

    @property
    def forward(self) -> np.ndarray:
        """Optical axis direction in world coordinates."""
        return self.R[2].copy()

    def project(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points.

        Parameters
        ----------
        points_mm : (..., 3) float

        Returns
        -------
        pixels_cr : (..., 2) float, pixel coordinates ``(col, row)``
        depth_mm : (...,) float, distance along the optical axis (negative behind the device)
        """
        pts = np.asarray(points_mm, float)
        dev = pts @ self.R.T + self.t
        depth = dev[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            proj = dev @ self.K.T
            pixels = proj[..., :2] / proj[..., 2:3]
        return pixels, depth

    def rays(self, pixels_cr: np.ndarray) -> np.ndarray:
        """Unit world directions of the rays through pixel coordinates ``(..., 2)`` (col, row)."""
        pix = np.asarray(pixels_cr, float)
        homog = np.concatenate([pix, np.ones(pix.shape[:-1] + (1,))], axis=-1)
        dev_dirs = homog @ np.linalg.inv(self.K).T
        world = dev_dirs @ self.R  # R^T applied to row vectors
        return world / np.linalg.norm(world, axis=-1, keepdims=True)

    def pixel_grid_rays(self, region_rc: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """Rays through the centres of all pixels in ``region_rc = (row0, col0, rows, cols)``.

        Returns (rows, cols, 3) unit directions.
        """
        if region_rc is None:
            region_rc = (0, 0, *self.size_rc)
        row0, col0, rows, cols = region_rc
        rr, cc = np.mgrid[row0:row0 + rows, col0:col0 + cols]
        return self.rays(np.stack([cc, rr], axis=-1).astype(float))


def reflect_device(device: PinholeDevice, *, plane_point_mm, plane_normal, name: str = "") -> PinholeDevice:
    """The virtual device seen in a planar mirror: the reflection of ``device`` in the plane.

    A world point X seen through the mirror lands where the real device would see its mirror
    image S(X); so ``virtual_from_world = device_from_world o S``. S is an improper isometry,
    hence ``det(R_virtual) = -det(R)``.
    """
    n = np.asarray(plane_normal, float)
    n = n / np.linalg.norm(n)
    p = np.asarray(plane_point_mm, float)
    householder = np.eye(3) - 2.0 * np.outer(n, n)
    offset = 2.0 * np.dot(p, n) * n  # S(X) = householder @ X + offset
    R = device.R @ householder
    t = device.R @ offset + device.t
    return PinholeDevice(device.K.copy(), R, t, device.size_rc, name or device.name)

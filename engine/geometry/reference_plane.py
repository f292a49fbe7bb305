"""The reference (synthetic focal) plane and its pixel grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ReferencePlane:
    """A plane in the world with a pixel grid.

    Reference pixel (col, row) is the world point
    ``origin_mm + col * px_mm * col_axis + row * px_mm * row_axis``; the plane's normal
    ``normal = col_axis x row_axis`` points away from the devices (into the scene).

    Attributes
    ----------
    center_mm : (3,) world position of the grid centre (the vergence point).
    col_axis, row_axis : (3,) orthonormal in-plane directions.
    shape_rc : (rows, cols) of the reference grid.
    px_mm : size of one reference pixel in mm.
    """

    center_mm: np.ndarray
    col_axis: np.ndarray
    row_axis: np.ndarray
    shape_rc: tuple[int, int]
    px_mm: float

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.col_axis, self.row_axis)
        return n / np.linalg.norm(n)

    @property
    def origin_mm(self) -> np.ndarray:
        rows, cols = self.shape_rc
        return (np.asarray(self.center_mm, float)
                - (cols - 1) / 2.0 * self.px_mm * np.asarray(self.col_axis, float)
                - (rows - 1) / 2.0 * self.px_mm * np.asarray(self.row_axis, float))

    def shifted(self, depth_mm: float) -> "ReferencePlane":
        """The parallel plane ``depth_mm`` towards the devices (positive = nearer), same grid."""
        return ReferencePlane(np.asarray(self.center_mm, float) - depth_mm * self.normal,
                              self.col_axis, self.row_axis, self.shape_rc, self.px_mm)

    def world_points(self, pixels_cr: np.ndarray) -> np.ndarray:
        """World points (..., 3) of reference pixel coordinates (..., 2) in (col, row)."""
        pix = np.asarray(pixels_cr, float)
        return (self.origin_mm + pix[..., :1] * self.px_mm * np.asarray(self.col_axis, float)
                + pix[..., 1:2] * self.px_mm * np.asarray(self.row_axis, float))

    def plane_coords(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference pixel coordinates (col, row) of the orthogonal projection of world points,
        and their signed distance towards the devices (positive = in front of the plane)."""
        rel = np.asarray(points_mm, float) - self.origin_mm
        col = rel @ np.asarray(self.col_axis, float) / self.px_mm
        row = rel @ np.asarray(self.row_axis, float) / self.px_mm
        return np.stack([col, row], axis=-1), -(rel @ self.normal)

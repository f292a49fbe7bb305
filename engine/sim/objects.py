"""Scene primitives: textured planes (tilted or not) and textured spheres.

Every primitive is parametrised by a texel grid, so illumination can be computed once per
texel and per projector (the "irradiance atlas") and then seen by every camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def sample(image: np.ndarray, tex_cr: np.ndarray, *, border: float = 0.0) -> np.ndarray:
    """Bilinear samples of ``image`` (rows, cols[, ch]) at texel coordinates (..., 2) (col, row)."""
    flat = tex_cr.reshape(-1, 2).astype(np.float32)
    n = flat.shape[0]
    width = 4096  # cv2.remap limits the output to fewer than 32767 columns
    padded = np.zeros((-(-n // width) * width, 2), np.float32)
    padded[:n] = flat
    grid = padded.reshape(-1, width, 2)
    out = cv2.remap(np.ascontiguousarray(image, np.float32), grid[..., 0], grid[..., 1],
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=border)
    out = out.reshape((-1,) + image.shape[2:])[:n]
    return out.reshape(tex_cr.shape[:-1] + image.shape[2:])


@dataclass
class Plane:
    """A rectangle of ``size_mm = (height, width)`` centred at ``center_mm``.

    Texel (row, col) of the texture covers the point
    ``center + ((col + 0.5) * texel - width / 2) * col_axis + ((row + 0.5) * texel - height / 2) * row_axis``.
    """

    name: str
    center_mm: np.ndarray
    col_axis: np.ndarray
    row_axis: np.ndarray
    size_mm: tuple[float, float]
    texel_mm: float
    albedo: np.ndarray  # (rows, cols, 3)
    alpha: np.ndarray   # (rows, cols)
    role: str = ""

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.col_axis, self.row_axis)
        return n / np.linalg.norm(n)

    def intersect(self, origins: np.ndarray, dirs: np.ndarray):
        """Ray parameters ``t`` (inf where missed) and texel coordinates (col, row)."""
        n = self.normal
        denom = dirs @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((self.center_mm - origins) @ n) / denom
        points = origins + t[..., None] * dirs
        rel = points - self.center_mm
        u = rel @ self.col_axis + self.size_mm[1] / 2
        v = rel @ self.row_axis + self.size_mm[0] / 2
        inside = (np.abs(denom) > 1e-12) & (t > 1e-6) & (u >= 0) & (u <= self.size_mm[1]) \
            & (v >= 0) & (v <= self.size_mm[0])
        t = np.where(inside, t, np.inf)
        tex = np.stack([u / self.texel_mm - 0.5, v / self.texel_mm - 0.5], axis=-1)
        return t, tex

    def texels(self):
        """World points (rows, cols, 3) and unit normals (rows, cols, 3) of all texel centres."""
        rows, cols = self.alpha.shape
        u = (np.arange(cols) + 0.5) * self.texel_mm - self.size_mm[1] / 2
        v = (np.arange(rows) + 0.5) * self.texel_mm - self.size_mm[0] / 2
        pts = (self.center_mm + u[None, :, None] * self.col_axis + v[:, None, None] * self.row_axis)
        return pts, np.broadcast_to(self.normal, pts.shape)

    def normals_at(self, tex_cr: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.normal, tex_cr.shape[:-1] + (3,))


@dataclass
class Sphere:
    """An opaque sphere with a latitude-longitude texture around ``pole`` (unit vector)."""

    name: str
    center_mm: np.ndarray
    radius_mm: float
    pole: np.ndarray
    meridian: np.ndarray
    texel_mm: float
    albedo: np.ndarray
    alpha: np.ndarray
    role: str = ""

    def _frame(self):
        third = np.cross(self.pole, self.meridian)
        return self.meridian, third, self.pole

    def _tex_from_normal(self, normals):
        a, b, c = self._frame()
        rows, cols = self.alpha.shape
        theta = np.arccos(np.clip(normals @ c, -1, 1))
        phi = np.mod(np.arctan2(normals @ b, normals @ a), 2 * np.pi)
        return np.stack([phi / (2 * np.pi) * cols - 0.5, theta / np.pi * rows - 0.5], axis=-1)

    def intersect(self, origins: np.ndarray, dirs: np.ndarray):
        oc = origins - self.center_mm
        b = np.sum(oc * dirs, axis=-1)
        c = np.sum(oc * oc, axis=-1) - self.radius_mm ** 2
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0))
        t0, t1 = -b - root, -b + root
        t = np.where(t0 > 1e-6, t0, np.where(t1 > 1e-6, t1, np.inf))
        t = np.where(disc >= 0, t, np.inf)
        points = origins + np.where(np.isfinite(t), t, 0)[..., None] * dirs
        normals = (points - self.center_mm) / self.radius_mm
        return t, self._tex_from_normal(normals)

    def texels(self):
        rows, cols = self.alpha.shape
        theta = (np.arange(rows) + 0.5) / rows * np.pi
        phi = (np.arange(cols) + 0.5) / cols * 2 * np.pi
        a, b, c = self._frame()
        normals = (np.sin(theta)[:, None, None] * (np.cos(phi)[None, :, None] * a + np.sin(phi)[None, :, None] * b)
                   + np.cos(theta)[:, None, None] * c)
        return self.center_mm + self.radius_mm * normals, normals

    def normals_at(self, tex_cr: np.ndarray) -> np.ndarray:
        rows, cols = self.alpha.shape
        phi = (tex_cr[..., 0] + 0.5) / cols * 2 * np.pi
        theta = (tex_cr[..., 1] + 0.5) / rows * np.pi
        a, b, c = self._frame()
        return (np.sin(theta)[..., None] * (np.cos(phi)[..., None] * a + np.sin(phi)[..., None] * b)
                + np.cos(theta)[..., None] * c)


def transmittance(objects, origins: np.ndarray, dirs: np.ndarray, lengths: np.ndarray,
                  *, skip: object | None = None) -> np.ndarray:
    """Fraction of light passing from ``origins`` along ``dirs`` for ``lengths`` mm.

    Each object crossed attenuates by ``1 - alpha`` at the crossing (planes: coverage; spheres
    are opaque). ``skip`` is the object the rays start on.
    """
    out = np.ones(origins.shape[:-1], np.float32)
    for obj in objects:
        if obj is skip:
            continue
        t, tex = obj.intersect(origins, dirs)
        hit = np.isfinite(t) & (t < lengths - 1e-3)
        if not hit.any():
            continue
        a = np.zeros_like(out)
        a[hit] = sample(obj.alpha, tex[hit])
        out *= 1.0 - a
    return out

"""A homogeneous participating medium (milky water in a tank).

- Attenuation: every light path inside the tank is attenuated by ``exp(-sigma_t * length)``,
  on the projector leg and on the camera leg (applied by ``engine.sim.renderer``).
- Single scattering: the projector beams scatter towards the camera along the camera rays.
  The in-scattered source ``sigma_s * p(theta) * E_k(x)`` is computed once per trial on a
  voxel grid of slices parallel to the focal plane (``E_k`` is projector k's irradiance at the
  voxel, with falloff, shadows and attenuation; ``p`` the Henyey-Greenstein phase function at
  the angle between the beam and the direction to the aperture centre). Each camera ray is
  integrated exactly at the slices it crosses, up to the surface it hits (coverage-weighted),
  with attenuation back to the camera, at a quarter of the camera resolution, then upsampled.
- Multiple scattering (approximation): a glow equal to the single-scattered image blurred by
  a Gaussian one transport mean free path wide (projected to camera pixels), scaled by the
  single-scattering albedo and ``multiple_scattering``. It conserves the blurred energy
  rather than solving the radiative transfer equation; it is enough to wash out the confocal
  effect as concentration doubles, as the paper observed.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.geometry.reference_plane import ReferencePlane
from engine.sim.resample import fixed_maps as _fixed_maps, remap as _remap

SLICES = 24
LATERAL_VOXELS = 64
CAMERA_STRIDE = 4


def _local(reference: ReferencePlane, points: np.ndarray) -> np.ndarray:
    rel = np.asarray(points, float) - np.asarray(reference.center_mm, float)
    return np.stack([rel @ reference.col_axis, rel @ reference.row_axis, -(rel @ reference.normal)], axis=-1)


def path_in_tank(reference: ReferencePlane, medium, points: np.ndarray, device_mm: np.ndarray) -> np.ndarray:
    """Length (mm) of the segment from each point (..., 3) to ``device_mm`` inside the tank."""
    a = _local(reference, points)
    b = _local(reference, np.broadcast_to(device_mm, np.shape(points)))
    d = b - a
    lo = np.array([-medium.half_width_mm, -medium.half_width_mm, medium.depth_range_mm[0]])
    hi = np.array([medium.half_width_mm, medium.half_width_mm, medium.depth_range_mm[1]])
    s_in = np.zeros(a.shape[:-1])
    s_out = np.ones(a.shape[:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(3):
            da = d[..., axis]
            s1 = (lo[axis] - a[..., axis]) / da
            s2 = (hi[axis] - a[..., axis]) / da
            parallel = np.abs(da) < 1e-12
            inside = (a[..., axis] >= lo[axis]) & (a[..., axis] <= hi[axis])
            s_lo = np.where(parallel, np.where(inside, 0.0, 2.0), np.minimum(s1, s2))
            s_hi = np.where(parallel, np.where(inside, 1.0, -1.0), np.maximum(s1, s2))
            s_in = np.maximum(s_in, s_lo)
            s_out = np.minimum(s_out, s_hi)
    return np.maximum(s_out - s_in, 0.0) * np.linalg.norm(d, axis=-1)


def ray_tank_interval(reference: ReferencePlane, medium, origin: np.ndarray, dirs: np.ndarray):
    """Entry and exit ray parameters (t_in, t_out) of rays ``origin + t * dirs`` in the tank
    (t_in == t_out where a ray misses it)."""
    a = _local(reference, np.broadcast_to(origin, dirs.shape))
    d = _local(reference, np.asarray(reference.center_mm, float) + dirs)
    lo = np.array([-medium.half_width_mm, -medium.half_width_mm, medium.depth_range_mm[0]])
    hi = np.array([medium.half_width_mm, medium.half_width_mm, medium.depth_range_mm[1]])
    t_in = np.zeros(dirs.shape[:-1])
    t_out = np.full(dirs.shape[:-1], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in range(3):
            t1 = (lo[axis] - a[..., axis]) / d[..., axis]
            t2 = (hi[axis] - a[..., axis]) / d[..., axis]
            t_in = np.maximum(t_in, np.nan_to_num(np.minimum(t1, t2), nan=-np.inf))
            t_out = np.minimum(t_out, np.nan_to_num(np.maximum(t1, t2), nan=np.inf))
    return t_in, np.maximum(t_out, t_in)


def henyey_greenstein(cos_theta: np.ndarray, g: float) -> np.ndarray:
    return (1 - g * g) / (4 * np.pi * np.power(1 + g * g - 2 * g * cos_theta, 1.5))


class VolumeTransport:
    """Precomputed single-scattering transport of one renderer (its rig and scene)."""

    def __init__(self, renderer, medium):
        self.renderer = renderer
        self.medium = medium
        ref = renderer.rig.reference
        back, front = medium.depth_range_mm
        hw = medium.half_width_mm
        self.depths = back + (np.arange(SLICES) + 0.5) * (front - back) / SLICES
        self.step_mm = (front - back) / SLICES
        self.voxel_mm = 2 * hw / LATERAL_VOXELS
        lateral = -hw + (np.arange(LATERAL_VOXELS) + 0.5) * self.voxel_mm
        centre = np.asarray(ref.center_mm, float)
        pts = (centre + lateral[None, None, :, None] * ref.col_axis
               + lateral[None, :, None, None] * ref.row_axis
               - self.depths[:, None, None, None] * ref.normal)
        pts = pts.reshape(SLICES * LATERAL_VOXELS, LATERAL_VOXELS, 3)
        to_cam = renderer.rig.aperture_center_mm - pts
        to_cam /= np.linalg.norm(to_cam, axis=-1, keepdims=True)
        self.lights = []
        for k, truth in enumerate(renderer.rig.projectors):
            crop_cr, gain = renderer.projector_leg_gain(pts, None, k)
            beam = pts - truth.device.center_mm
            beam /= np.linalg.norm(beam, axis=-1, keepdims=True)
            gain = gain * medium.sigma_s_per_mm * henyey_greenstein(np.sum(beam * to_cam, axis=-1), medium.g)
            map1, map2 = _fixed_maps(crop_cr)
            self.lights.append((k, map1, map2, gain.astype(np.float32)))
        self.cameras = [self._camera(i) for i in range(len(renderer.rig.cameras))]
        omega = medium.sigma_s_per_mm / max(medium.sigma_t_per_mm, 1e-12)
        self.glow_gain = medium.multiple_scattering * omega if renderer.options.multiple_scattering else 0.0
        pixel_mm = renderer.rig.focal_distance_mm / renderer.rig.cameras[0].device.K[0, 0]
        self.glow_sigma_px = float(np.clip(1.0 / max(medium.sigma_t_per_mm, 1e-6) / pixel_mm, 2.0, 60.0))

    def _camera(self, i: int):
        renderer = self.renderer
        ref = renderer.rig.reference
        truth = renderer.rig.cameras[i]
        row0, col0, rows, cols = truth.region_rc
        rr = np.arange(row0 + CAMERA_STRIDE / 2 - 0.5, row0 + rows, CAMERA_STRIDE)
        cc = np.arange(col0 + CAMERA_STRIDE / 2 - 0.5, col0 + cols, CAMERA_STRIDE)
        grid = np.stack(np.meshgrid(cc, rr), axis=-1)
        dirs = truth.device.rays(grid)
        origin = truth.device.center_mm
        origins = np.broadcast_to(origin, dirs.shape)
        hits = renderer.surface_hits(origins, dirs)
        leg = renderer.camera_leg_factor(i, dirs)
        n = ref.normal
        centre = np.asarray(ref.center_mm, float)
        hw = self.medium.half_width_mm
        maps, weights = [], []
        cos_n = np.abs(dirs @ n)
        t_in, t_out = ray_tank_interval(ref, self.medium, origin, dirs)
        for depth in self.depths:
            plane_pt = centre - depth * n
            t = ((plane_pt - origin) @ n) / (dirs @ n)
            pts = origin + t[..., None] * dirs
            local = _local(ref, pts)
            col = (local[..., 0] + hw) / self.voxel_mm - 0.5
            row = (local[..., 1] + hw) / self.voxel_mm - 0.5
            inside = (np.abs(local[..., 0]) <= hw) & (np.abs(local[..., 1]) <= hw) & (t > 0)
            front = np.ones(t.shape, np.float32)
            for t_o, _, alpha in hits:
                front *= np.where(t_o < t, 1.0 - alpha, 1.0)
            att = np.exp(-self.medium.sigma_t_per_mm * (np.clip(t, t_in, t_out) - t_in))
            w = np.where(inside, front * att * leg * self.step_mm / cos_n, 0.0)
            slice_index = int(np.argmin(np.abs(self.depths - depth)))
            maps.append(np.stack([col, row + slice_index * LATERAL_VOXELS], axis=-1))
            weights.append(w.astype(np.float32))
        map1, map2 = _fixed_maps(np.concatenate(maps, axis=0))
        return map1, map2, np.stack(weights), (rows, cols)

    def views(self, sources: list[np.ndarray]) -> list[np.ndarray]:
        """Per camera, the in-scattered signal at full region resolution."""
        source = np.zeros((SLICES * LATERAL_VOXELS, LATERAL_VOXELS), np.float32)
        for k, map1, map2, gain in self.lights:
            cv2.accumulateProduct(_remap(sources[k], map1, map2), gain, source)
        out = []
        for map1, map2, weights, (rows, cols) in self.cameras:
            samples = _remap(source, map1, map2).reshape(weights.shape)
            small = np.sum(samples * weights, axis=0)
            if self.glow_gain > 0:
                # The glow is smooth: blur at the integration's quarter resolution.
                small = small + self.glow_gain * cv2.GaussianBlur(small, (0, 0), self.glow_sigma_px / CAMERA_STRIDE)
            out.append(cv2.resize(small, (cols, rows), interpolation=cv2.INTER_LINEAR))
        return out

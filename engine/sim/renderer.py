"""The simulated bench: physical projector frame in, physical camera frame out.

Light transport is linear in the projector frame and the geometry is fixed, so the renderer
precomputes it once per (rig, scene) and each trial only resamples the frame:

1. Projector: the frame becomes light through the projector's response (black level, gamma,
   power). Each virtual projector takes its region of the physical frame, widened by a band
   that leaks into it at the ``crosstalk`` fraction, blurred by its own defocus (mirrors at
   different distances: no single plane of best focus).
2. Irradiance atlas: every scene object carries a texel grid; each texel gets, from each
   virtual projector, the light of the projector pixel it projects to, times the cosine, the
   inverse-square falloff (normalised to 1 at the focal point's distance), the mirror's
   reflectivity, the shadow transmittance of every object between them (leaf coverage,
   opaque spheres) and the medium's attenuation on that leg.
3. Cameras: each virtual camera pixel composites the objects along its ray front to back
   (coverage alpha), times the albedo, the mirror's reflectivity, vignetting and the medium's
   attenuation on the camera leg; single scattering in the medium adds in-scattered beam
   light along the ray (``engine.sim.medium``); the view is blurred and written into its
   region of the physical camera frame.
4. Sensor (``engine.sim.sensor``): electrons, shot and read noise, full well, black level,
   response curve, bit depth; optional RGGB mosaic of the colour render.

A frame-id card: projector pixels of the rig's frame-id patch (outside the mirrors) light a
white card next to the mirror array that the coaxial camera sees directly, so acquisition can
read which frame was on the projector when a camera frame was taken.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import cv2
import numpy as np

from engine.base.frames import check_frame
from engine.rigs.build import RigGeometry
from engine.sim import medium as medium_model
from engine.sim.objects import Sphere, sample, transmittance
from engine.sim.resample import fixed_maps as _fixed_maps, remap as _remap
from engine.sim.scene import Scene
from engine.sim.sensor import SensorOptions, bayer_mosaic, electrons_to_dn

FRAME_ID_CARD_GAIN = 8.0
# Irradiance is computed on blocks of IRRADIANCE_STRIDE^2 texels and interpolated back: light
# varies on the scale of a projector pixel (about 2.5 texels at the demo rig's focal plane,
# blurred further by the optics), albedo on the scale of a texel.
IRRADIANCE_STRIDE = 2


@dataclass(frozen=True)
class SimOptions:
    """Switches for each part of the model (all on by default)."""

    shadows: bool = True
    falloff: bool = True
    cosine: bool = True
    projector_blur: bool = True
    camera_blur: bool = True
    crosstalk: bool = True
    vignetting: bool = True
    medium: bool = True
    multiple_scattering: bool = True
    shot_noise: bool = True
    read_noise: bool = True
    quantize: bool = True
    colour: bool | None = None  # None: colour when the rig's camera has a Bayer mosaic
    frame_id: bool = True

    @staticmethod
    def idealised() -> "SimOptions":
        """No noise, no blur, no crosstalk, no vignetting: the design note's idealised bench."""
        return SimOptions(projector_blur=False, camera_blur=False, crosstalk=False, vignetting=False,
                          shot_noise=False, read_noise=False, quantize=False)


@dataclass
class _Source:
    physical_index: int
    crop: tuple[int, int, int, int]  # row0, col0, row1, col1
    window: np.ndarray
    blur_px: float


@dataclass
class _Lighting:
    projector: int
    map1: np.ndarray
    map2: np.ndarray
    gain: np.ndarray


@dataclass
class _ViewLayer:
    obj: int
    map1: np.ndarray
    map2: np.ndarray
    weight: np.ndarray


class SceneRenderer:
    """Renders physical camera frames of ``scene`` on ``rig`` from physical projector frames.

    Parameters
    ----------
    rig : RigGeometry (true geometry; the engine never reads it, only tests and truth do).
    scene : Scene built on ``rig.reference``.
    seed : seed of the sensor noise; the n-th frame rendered is the same for the same seed.
    options : SimOptions.
    """

    def __init__(self, rig: RigGeometry, scene: Scene, *, seed: int = 0, options: SimOptions = SimOptions()):
        self.rig = rig
        self.scene = scene
        self.options = options
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.colour = rig.spec.camera.bayer if options.colour is None else options.colour
        self.medium = scene.medium if options.medium else None
        self._sources = [self._source(k) for k in range(len(rig.projectors))]
        camera_hits = [self._camera_hits(i) for i in range(len(rig.cameras))]
        # Only texels some camera sees need light: big backdrops and the far sides of spheres
        # would otherwise cost most of every trial.
        self.texel_windows = self._texel_windows(camera_hits)
        self._lighting = [self._object_lighting(o) for o in range(len(scene.objects))]
        self._views = [self._camera_layers(hits) for hits in camera_hits]
        self._volume = (medium_model.VolumeTransport(self, self.medium) if self.medium is not None else None)

    # ---------------------------------------------------------------- precomputation
    def _source(self, k: int) -> _Source:
        truth = self.rig.projectors[k]
        p = self.rig.spec.projector
        blur = 0.0
        if self.options.projector_blur:
            blur = p.base_blur_px + p.defocus_px_per_mm * abs(truth.focus_error_mm)
        leak = p.crosstalk if self.options.crosstalk else 0.0
        band = p.crosstalk_px if leak > 0 else 0
        pad = band + int(np.ceil(3 * blur)) + 1
        rows, cols = self.rig.projector_format.shape_rc
        row0, col0, h, w = truth.region_rc
        crop = (max(0, row0 - pad), max(0, col0 - pad), min(rows, row0 + h + pad), min(cols, col0 + w + pad))
        window = np.zeros((crop[2] - crop[0], crop[3] - crop[1]), np.float32)
        if band:
            window[max(0, row0 - band - crop[0]):row0 + h + band - crop[0],
                   max(0, col0 - band - crop[1]):col0 + w + band - crop[1]] = leak
        window[row0 - crop[0]:row0 + h - crop[0], col0 - crop[1]:col0 + w - crop[1]] = 1.0
        return _Source(truth.physical_index, crop, window, blur)

    def _reflectivity(self) -> float:
        m = self.rig.spec.mirror_array
        return m.reflectivity if m is not None else 1.0

    def projector_leg_gain(self, points: np.ndarray, normals: np.ndarray | None, k: int, *,
                           skip=None, two_sided: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Crop coordinates (..., 2) and gain (...) of virtual projector ``k`` at world points."""
        truth = self.rig.projectors[k]
        device = truth.device
        pix, depth = device.project(points)
        src = self._sources[k]
        crop_cr = pix - np.array([src.crop[1], src.crop[0]], float)
        to_dev = device.center_mm - points
        dist = np.linalg.norm(to_dev, axis=-1)
        light_dir = to_dev / dist[..., None]
        gain = np.full(dist.shape, self._reflectivity(), np.float32)
        if self.options.falloff:
            ref_dist = np.linalg.norm(np.asarray(self.rig.reference.center_mm) - device.center_mm)
            gain *= (ref_dist / dist) ** 2
        if normals is not None and self.options.cosine:
            cos = np.sum(normals * light_dir, axis=-1)
            gain *= np.abs(cos) if two_sided else np.maximum(cos, 0.0)
        if self.options.shadows:
            gain *= transmittance(self.scene.objects, points + 1e-3 * light_dir, light_dir, dist, skip=skip)
        if self.medium is not None:
            gain *= np.exp(-self.medium.sigma_t_per_mm * medium_model.path_in_tank(
                self.rig.reference, self.medium, points, device.center_mm))
        gain = np.where(depth > 0, gain, 0.0).astype(np.float32)
        return crop_cr, gain

    def _texel_windows(self, camera_hits) -> list[tuple[slice, slice]]:
        """Per object, the (rows, cols) slices of its texel grid that any camera sees."""
        windows = []
        for o, obj in enumerate(self.scene.objects):
            rows, cols = obj.alpha.shape
            seen = [tex[weight > 0] for hits in camera_hits for (o2, tex, weight) in hits if o2 == o]
            seen = np.concatenate(seen) if seen else np.zeros((0, 2))
            if len(seen) == 0:
                windows.append((slice(0, 0), slice(0, 0)))
                continue
            c0, r0 = np.maximum(np.floor(seen.min(axis=0)).astype(int) - 2, 0)
            c1, r1 = np.ceil(seen.max(axis=0)).astype(int) + 3
            stride = IRRADIANCE_STRIDE
            r1 = min(r0 + -(-(r1 - r0) // stride) * stride, rows - (rows - r0) % stride)
            c1 = min(c0 + -(-(c1 - c0) // stride) * stride, cols - (cols - c0) % stride)
            windows.append((slice(r0, r1), slice(c0, c1)))
        return windows

    @staticmethod
    def _blocks(values: np.ndarray) -> np.ndarray:
        """Means over IRRADIANCE_STRIDE^2 blocks of a (rows, cols, 3) texel array."""
        k = IRRADIANCE_STRIDE
        rows, cols = values.shape[0] // k, values.shape[1] // k
        return values[:rows * k, :cols * k].reshape(rows, k, cols, k, -1).mean(axis=(1, 3))

    def _object_lighting(self, o: int) -> list[_Lighting]:
        obj = self.scene.objects[o]
        window = self.texel_windows[o]
        points, normals = obj.texels()
        points, normals = self._blocks(points[window]), self._blocks(normals[window])
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        if points.size == 0:
            return []
        out = []
        for k in range(len(self.rig.projectors)):
            crop_cr, gain = self.projector_leg_gain(points, normals, k, skip=obj,
                                                    two_sided=not isinstance(obj, Sphere))
            src = self._sources[k]
            h, w = src.window.shape
            inside = (crop_cr[..., 0] > -1) & (crop_cr[..., 0] < w) & (crop_cr[..., 1] > -1) & (crop_cr[..., 1] < h)
            gain = np.where(inside, gain, 0.0).astype(np.float32)
            if not gain.any():
                continue
            map1, map2 = _fixed_maps(crop_cr)
            out.append(_Lighting(k, map1, map2, gain))
        return out

    def camera_rays(self, i: int):
        truth = self.rig.cameras[i]
        dirs = truth.device.pixel_grid_rays(truth.region_rc)
        origins = np.broadcast_to(truth.device.center_mm, dirs.shape)
        return origins, dirs

    def camera_leg_factor(self, i: int, dirs: np.ndarray) -> np.ndarray:
        factor = np.full(dirs.shape[:-1], self._reflectivity(), np.float32)
        vignetting = self.rig.spec.camera.vignetting
        if self.options.vignetting and vignetting > 0:
            cos = np.abs(dirs @ self.rig.cameras[i].device.forward)
            factor *= 1.0 - vignetting * (1.0 - cos ** 4) / max(1e-9, 1.0 - self._edge_cos4())
        return factor

    def _edge_cos4(self) -> float:
        # cos^4 at the corner of the physical camera frame, so ``vignetting`` is the corner loss.
        c = self.rig.spec.camera
        K = self.rig.cameras[0].device.K
        half = np.hypot(c.size_rc[0] / 2 / K[1, 1], c.size_rc[1] / 2 / K[0, 0])
        return float(np.cos(np.arctan(half)) ** 4)

    def surface_hits(self, origins, dirs):
        """Per object: ray parameter t (inf when missed), texel coords and coverage alpha."""
        hits = []
        for obj in self.scene.objects:
            t, tex = obj.intersect(origins, dirs)
            alpha = np.zeros(t.shape, np.float32)
            hit = np.isfinite(t)
            if hit.any():
                alpha[hit] = sample(obj.alpha, tex[hit])
            hits.append((t, tex, alpha))
        return hits

    def _camera_hits(self, i: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Per object seen by camera ``i``: (object, texel coords, compositing weight)."""
        origins, dirs = self.camera_rays(i)
        hits = self.surface_hits(origins, dirs)
        leg = self.camera_leg_factor(i, dirs)
        if self.medium is not None:
            t_in, t_out = medium_model.ray_tank_interval(self.rig.reference, self.medium,
                                                         self.rig.cameras[i].device.center_mm, dirs)
        layers = []
        for o, (t, tex, alpha) in enumerate(hits):
            front = np.ones_like(alpha)
            for o2, (t2, _, alpha2) in enumerate(hits):
                if o2 != o:
                    front *= np.where(t2 < t, 1.0 - alpha2, 1.0)
            weight = alpha * front * leg
            if self.medium is not None:
                weight *= np.exp(-self.medium.sigma_t_per_mm * (np.clip(t, t_in, t_out) - t_in))
            weight = np.where(np.isfinite(t), weight, 0.0).astype(np.float32)
            if weight.any():
                layers.append((o, np.where(np.isfinite(t)[..., None], tex, -10.0), weight))
        return layers

    def _camera_layers(self, hits) -> list[_ViewLayer]:
        layers = []
        for o, tex, weight in hits:
            rows, cols = self.texel_windows[o]
            map1, map2 = _fixed_maps(tex - np.array([cols.start, rows.start], float))
            layers.append(_ViewLayer(o, map1, map2, weight))
        return layers

    # ---------------------------------------------------------------- per trial
    def projector_light(self, frame: np.ndarray) -> np.ndarray:
        """Light leaving each projector pixel (count, rows, cols) float32, in irradiance units."""
        p = self.rig.spec.projector
        fmt = self.rig.projector_format
        check_frame(frame, shape=fmt.array_shape, dtype=fmt.dtype, what="projector frame")
        top = float(np.iinfo(frame.dtype).max)
        if frame.dtype == np.uint8:
            lut = (p.power * (p.black_level + (1 - p.black_level) * (np.arange(256) / top) ** p.gamma)).astype(np.float32)
            return lut[frame]
        x = frame.astype(np.float32) / top
        return (p.power * (p.black_level + (1 - p.black_level) * np.power(x, p.gamma))).astype(np.float32)

    def virtual_sources(self, light: np.ndarray) -> list[np.ndarray]:
        out = []
        for src in self._sources:
            r0, c0, r1, c1 = src.crop
            img = light[src.physical_index, r0:r1, c0:c1] * src.window
            if src.blur_px > 0 and img.any():  # a dark source blurs to the same zeros
                img = cv2.GaussianBlur(img, (0, 0), src.blur_px)
            out.append(np.ascontiguousarray(img, np.float32))
        return out

    def irradiance(self, sources: list[np.ndarray]) -> list[np.ndarray]:
        """Irradiance on every object's texel grid, inside ``texel_windows`` (what cameras see)."""
        return [irr for irr, _ in self._irradiance(sources)]

    def _irradiance(self, sources: list[np.ndarray]) -> list[tuple[np.ndarray, bool]]:
        """``irradiance``, each with whether any light reached the object (else all zeros).

        A calibration frame lights one projector's region or only the frame-id card: the dark
        sources are skipped, which leaves every sum as it was (light and gains are >= 0 and
        finite, so each skipped term was +0)."""
        out = []
        k = IRRADIANCE_STRIDE
        lit = [bool(source.any()) for source in sources]
        for obj, window, lights in zip(self.scene.objects, self.texel_windows, self._lighting):
            rows, cols = obj.alpha[window].shape
            lights = [light for light in lights if lit[light.projector]]
            if not lights or not rows // k or not cols // k:
                out.append((np.zeros((rows, cols), np.float32), False))
                continue
            irr = np.zeros((rows // k, cols // k), np.float32)
            for light in lights:
                cv2.accumulateProduct(_remap(sources[light.projector], light.map1, light.map2), light.gain, irr)
            # Block centres sit at texel (k i + (k - 1) / 2): exactly where cv2.resize puts them.
            out.append((cv2.resize(irr, (cols, rows), interpolation=cv2.INTER_LINEAR), True))
        return out

    def radiance_views(self, frame: np.ndarray, *, light: np.ndarray | None = None) -> list[np.ndarray]:
        """Per virtual camera, the expected signal (rows_i, cols_i[, 3]) before the sensor,
        in units of irradiance x albedo (``light``: the frame's ``projector_light``, if known)."""
        sources = self.virtual_sources(self.projector_light(frame) if light is None else light)
        irr, lit = zip(*self._irradiance(sources)) if self.scene.objects else ((), ())
        albedo = [obj.albedo[w] for obj, w in zip(self.scene.objects, self.texel_windows)]
        if self.colour:
            radiance = [np.ascontiguousarray(e[..., None] * a, np.float32) if on else None
                        for e, a, on in zip(irr, albedo, lit)]
        else:
            radiance = [np.ascontiguousarray(e * a[..., 1], np.float32) if on else None
                        for e, a, on in zip(irr, albedo, lit)]
        scatter = self._volume.views(sources) if self._volume is not None else None
        views = []
        for i, layers in enumerate(self._views):
            rows, cols = self.rig.cameras[i].region_rc[2:]
            view = np.zeros((rows, cols, 3) if self.colour else (rows, cols), np.float32)
            layers = [layer for layer in layers if lit[layer.obj]]  # the others add +0
            for layer in layers:
                sampled = _remap(radiance[layer.obj], layer.map1, layer.map2)
                weight = layer.weight[..., None] if self.colour else layer.weight
                view += sampled * weight
            if scatter is not None:
                view += scatter[i][..., None] if self.colour else scatter[i]
            if self.options.camera_blur and self.rig.spec.camera.blur_px > 0 and (layers or scatter is not None):
                view = cv2.GaussianBlur(view, (0, 0), self.rig.spec.camera.blur_px)
            views.append(view)
        return views

    def expected_electrons(self, frame: np.ndarray, *, exposure_s: float | None = None) -> np.ndarray:
        """Noise-free expected electrons of the physical camera frame (count, rows, cols[, 3])."""
        fmt = self.rig.camera_format
        c = self.rig.spec.camera
        shape = fmt.array_shape + ((3,) if self.colour else ())
        out = np.zeros(shape, np.float32)
        scale = c.electrons_per_s * (c.exposure_s if exposure_s is None else exposure_s)
        light = self.projector_light(frame)
        for truth, view in zip(self.rig.cameras, self.radiance_views(frame, light=light)):
            row0, col0, rows, cols = truth.region_rc
            out[truth.physical_index, row0:row0 + rows, col0:col0 + cols] += view * scale
        if self.options.frame_id and self.rig.frame_id:
            self._frame_id_card(light[0], out, scale)
        return out

    def _frame_id_card(self, light: np.ndarray, out: np.ndarray, scale: float) -> None:
        fid = self.rig.frame_id
        K_p = self.rig.projectors[0].device.K
        K_c = self.rig.cameras[0].device.K
        r0, c0, h, w = fid["camera_rc"]
        proj_from_cam = K_p @ np.linalg.inv(K_c)
        shift = np.array([[1, 0, c0], [0, 1, r0], [0, 0, 1]], float)
        patch = cv2.warpPerspective(light, proj_from_cam @ shift, (w, h),
                                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        if self.colour:
            patch = patch[..., None]
        out[0, r0:r0 + h, c0:c0 + w] += FRAME_ID_CARD_GAIN * patch * scale

    def render(self, frame: np.ndarray, *, exposure_s: float | None = None,
               noise_key: int | None = None) -> np.ndarray:
        """The physical camera frame (count, rows, cols) uint16 for a projector frame.

        ``noise_key`` makes the noise a function of (seed, key) instead of the renderer's running
        stream, so a resumed acquisition sees the same noise for the same frame id.
        """
        electrons = self.expected_electrons(frame, exposure_s=exposure_s)
        if self.colour:
            electrons = np.stack([bayer_mosaic(e) for e in electrons])
        sensor = SensorOptions(self.options.shot_noise, self.options.read_noise, self.options.quantize)
        rng = self.rng if noise_key is None else np.random.default_rng([self.seed, int(noise_key)])
        return electrons_to_dn(electrons, self.rig.spec.camera, rng, options=sensor)

    def sharing_transport(self, *, seed: int, rig: RigGeometry | None = None,
                          scene: Scene | None = None) -> "SceneRenderer":
        """A renderer with this one's precomputed transport (shared, never written after
        ``__init__``) and its own noise generator seeded with ``seed``: the same frames as a
        renderer built afresh with that seed. ``rig`` and ``scene``: the caller's own objects,
        equal in content to this one's (``engine.sim.load.make_renderer`` keys on them)."""
        twin = copy.copy(self)
        twin.seed, twin.rng = seed, np.random.default_rng(seed)
        twin.rig, twin.scene = rig or self.rig, scene or self.scene
        return twin

    def with_options(self, **changes) -> "SceneRenderer":
        return SceneRenderer(self.rig, self.scene, seed=self.seed, options=replace(self.options, **changes))

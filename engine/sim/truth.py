"""Ground truth of the simulated bench, kept apart from what the engine may read.

``calibration_from_truth`` fills the engine's ``Calibration`` from the rig's true geometry
(the stand-in until geometry is measured from images); ``ground_truth`` tells tests what the
reference viewpoint really sees: depth per reference pixel, the on-focal-plane mask, and the
unoccluded image of the scene's target object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.calib.structure import Calibration, VirtualDevice
from engine.geometry.homography import device_from_plane
from engine.rigs.build import RigGeometry, TrueDevice
from engine.sim.objects import sample


def frame_from_ref(rig: RigGeometry, truth: TrueDevice, *, depth_mm: float = 0.0) -> np.ndarray:
    """True homography reference pixels -> physical frame pixels for the plane at ``depth_mm``."""
    ref = rig.reference.shifted(depth_mm)
    return device_from_plane(truth.device, origin_mm=ref.origin_mm, col_axis_mm=ref.px_mm * ref.col_axis,
                             row_axis_mm=ref.px_mm * ref.row_axis)


def calibration_from_truth(rig: RigGeometry) -> Calibration:
    """The engine's calibration structure filled with the simulator's true geometry."""
    ref = rig.reference

    def virtual(truth: TrueDevice) -> VirtualDevice:
        aperture, height = ref.plane_coords(truth.device.center_mm)
        return VirtualDevice(truth.device.name, truth.physical_index, truth.region_rc,
                             frame_from_ref(rig, truth), aperture, truth.coaxial_with,
                             float(height))

    return Calibration(
        rig_name=rig.spec.name, ref_shape_rc=ref.shape_rc, ref_px_mm=ref.px_mm,
        focal_distance_mm=rig.focal_distance_mm,
        projectors=tuple(virtual(p) for p in rig.projectors),
        cameras=tuple(virtual(c) for c in rig.cameras),
        projector_format=rig.projector_format, camera_format=rig.camera_format,
        source="simulator-truth", frame_id=dict(rig.frame_id), radiometry=true_radiometry(rig))


def true_radiometry(rig: RigGeometry) -> dict:
    """The camera's and projector's true responses, as ``Calibration.radiometry`` holds them.

    Camera: codes -> light in units of the full well (the black level maps to 0, the white
    level to 1; codes below black stay negative so read noise averages out). Projector: codes
    -> relative light, present only when the projector is not linear.
    """
    from engine.calib.radiometric import Response

    c = rig.spec.camera
    black, white = float(c.black_level_dn), float((1 << c.bit_depth) - 1)
    top = float(np.iinfo(rig.camera_format.dtype).max)
    if c.response == "linear":
        codes = np.array([0.0, top])
        light = (codes - black) / (white - black)
    else:
        codes = np.unique(np.concatenate([[0.0], np.linspace(black, white, 512), [top]]))
        light = np.clip((codes - black) / (white - black), 0, 1) ** c.response_gamma
    out = {"camera": Response(c.response, codes, light[:, None], int(top)).to_json()}
    p = rig.spec.projector
    if p.gamma != 1.0 or p.black_level != 0.0:
        pmax = float(np.iinfo(p.dtype).max)
        pcodes = np.linspace(0.0, pmax, 256)
        plight = p.black_level + (1 - p.black_level) * (pcodes / pmax) ** p.gamma
        out["projector"] = Response("gamma", pcodes, plight[:, None], int(pmax)).to_json()
    return out


@dataclass(frozen=True)
class GroundTruth:
    """What the reference viewpoint (the aperture centre) sees through each reference pixel.

    Attributes
    ----------
    depth_mm : (rows, cols) float32, depth of the first surface (coverage >= 0.5) in front of
        the focal plane; NaN where nothing is hit.
    visible_object : (rows, cols) int16, index of that object in ``scene.objects`` or -1.
    target_image : (rows, cols) float32, the target object's albedo seen with every other
        object removed (0 where the target is not there).
    target_visible : (rows, cols) bool, the target is the first surface seen.
    """

    depth_mm: np.ndarray
    visible_object: np.ndarray
    target_image: np.ndarray
    target_visible: np.ndarray

    def on_plane(self, *, tolerance_mm: float = 1.0) -> np.ndarray:
        return np.abs(np.nan_to_num(self.depth_mm, nan=np.inf)) <= tolerance_mm


def reference_rays(rig: RigGeometry, *, depth_mm: float = 0.0, viewpoint_mm=None,
                   focal_depth_mm: float | None = None):
    """Rays from the aperture centre (or ``viewpoint_mm``) through every reference pixel of the
    plane at ``depth_mm``; or, with ``focal_depth_mm``, through the points of the plane at that
    depth that the aperture centre sees through each reference pixel (the focal plane's pixels
    as ``Calibration.at_depth`` registers them: a view rectified there shows them)."""
    ref = rig.reference.shifted(depth_mm)
    rows, cols = ref.shape_rc
    rr, cc = np.mgrid[0:rows, 0:cols]
    points = ref.world_points(np.stack([cc, rr], axis=-1).astype(float))
    if focal_depth_mm:
        centre = np.asarray(rig.aperture_center_mm, float)
        _, height = rig.reference.plane_coords(centre)
        on_ref = rig.reference.world_points(np.stack([cc, rr], axis=-1).astype(float))
        points = centre + (1.0 - float(focal_depth_mm) / float(height)) * (on_ref - centre)
    origin = np.asarray(rig.aperture_center_mm if viewpoint_mm is None else viewpoint_mm, float)
    dirs = points - origin
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    return np.broadcast_to(origin, dirs.shape), dirs


def ground_truth(renderer, *, depth_mm: float = 0.0, camera: int | None = None,
                 focal_depth_mm: float | None = None) -> GroundTruth:
    """Ground truth seen from the aperture centre, or from virtual camera ``camera`` (what its
    rectified view shows at each reference pixel); ``focal_depth_mm``: what its view rectified
    at that focal plane shows (``reference_rays``)."""
    rig, scene = renderer.rig, renderer.scene
    viewpoint = None if camera is None else rig.cameras[camera].device.center_mm
    origins, dirs = reference_rays(rig, depth_mm=depth_mm, viewpoint_mm=viewpoint,
                                   focal_depth_mm=focal_depth_mm)
    shape = dirs.shape[:-1]
    best_t = np.full(shape, np.inf)
    best_obj = np.full(shape, -1, np.int16)
    target_image = np.zeros(shape, np.float32)
    for index, obj in enumerate(scene.objects):
        t, tex = obj.intersect(origins, dirs)
        hit = np.isfinite(t)
        alpha = np.zeros(shape, np.float32)
        alpha[hit] = sample(obj.alpha, tex[hit])
        solid = hit & (alpha >= 0.5) & (t < best_t)
        best_t = np.where(solid, t, best_t)
        best_obj = np.where(solid, index, best_obj)
        if scene.target == obj.name:
            albedo = np.zeros(shape, np.float32)
            albedo[hit] = sample(obj.albedo[..., 1], tex[hit])
            target_image = albedo * alpha
    points = origins + np.where(np.isfinite(best_t), best_t, 0.0)[..., None] * dirs
    _, depth = rig.reference.plane_coords(points)
    depth = np.where(best_obj >= 0, depth, np.nan).astype(np.float32)
    target_index = next((i for i, o in enumerate(scene.objects) if o.name == scene.target), -2)
    return GroundTruth(depth, best_obj, target_image, best_obj == target_index)

"""Build the true geometry of a rig: reference plane and every virtual device.

For a mirror array the construction follows the paper's figure 4. The physical projector P
sits at the origin looking along +z at a grid of mirrors ``mirror_distance_mm`` away; light
returns at ``return_angle_deg`` from the projector axis to the focal point F, with a total
path P -> mirror -> F of ``focal_distance_mm`` (where the projector is focused). Each mirror is
the perpendicular bisector of P and its virtual projector C_k, and the C_k are chosen (Newton
on two unknowns each) on a plane parallel to the focal plane such that virtual projector k
sees F at the centre of its cell of the physical frame. Virtual devices therefore lie exactly
on a common aperture plane (so plane + parallax is exact) while each still frames the focal
point; their distances to F differ, so no single plane is in focus for all of them (the
per-mirror defocus the paper notes). Every virtual device is a reflection: ``det(R) = -1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.base.frames import FrameFormat
from engine.errors import SacError
from engine.geometry.pinhole import PinholeDevice, intrinsics_from_fov, look_at, reflect_device
from engine.geometry.reference_plane import ReferencePlane
from engine.rigs.schema import RigSpec


@dataclass(frozen=True)
class TrueDevice:
    """A virtual device as the simulator knows it."""

    device: PinholeDevice
    physical_index: int
    region_rc: tuple[int, int, int, int]
    coaxial_with: int | None = None
    focus_error_mm: float = 0.0


@dataclass(frozen=True)
class RigGeometry:
    """The true geometry of a rig."""

    spec: RigSpec
    reference: ReferencePlane
    projectors: tuple[TrueDevice, ...]
    cameras: tuple[TrueDevice, ...]
    projector_format: FrameFormat
    camera_format: FrameFormat
    aperture_center_mm: np.ndarray
    focal_distance_mm: float
    frame_id: dict
    mirrors: tuple[tuple[np.ndarray, np.ndarray], ...] = ()


def _grid_regions(size_rc, grid_rc, *, border_px: int, gap_px: int) -> list[tuple[int, int, int, int]]:
    rows, cols = size_rc
    grows, gcols = grid_rc
    usable_r, usable_c = rows - 2 * border_px, cols - 2 * border_px
    cell_r, cell_c = usable_r // grows, usable_c // gcols
    if cell_r <= gap_px + 4 or cell_c <= gap_px + 4:
        raise SacError(f"mirror cells of {cell_r}x{cell_c} px leave no room for gap_px={gap_px}")
    off_r = border_px + (usable_r - cell_r * grows) // 2
    off_c = border_px + (usable_c - cell_c * gcols) // 2
    half = gap_px // 2
    return [(off_r + i * cell_r + half, off_c + j * cell_c + half, cell_r - gap_px, cell_c - gap_px)
            for i in range(grows) for j in range(gcols)]


def _region_center_cr(region_rc) -> np.ndarray:
    row0, col0, rows, cols = region_rc
    return np.array([col0 + (cols - 1) / 2.0, row0 + (rows - 1) / 2.0])


def _bisector_reflection(device: PinholeDevice, virtual_center: np.ndarray) -> tuple[PinholeDevice, tuple]:
    real = device.center_mm
    normal = virtual_center - real
    normal /= np.linalg.norm(normal)
    point = (real + virtual_center) / 2.0
    return reflect_device(device, plane_point_mm=point, plane_normal=normal), (point, normal)


def _mirror_array(spec: RigSpec):
    m = spec.mirror_array
    p_spec, c_spec = spec.projector, spec.camera
    K_p = intrinsics_from_fov(size_rc=p_spec.size_rc, fov_deg=p_spec.fov_deg)
    projector = PinholeDevice.at(K=K_p, R=np.eye(3), center_mm=np.zeros(3), size_rc=p_spec.size_rc)
    # The camera is coaxial with the projector through the beamsplitter: same centre and axes.
    K_c = intrinsics_from_fov(size_rc=c_spec.size_rc, fov_deg=c_spec.fov_deg)
    camera = PinholeDevice.at(K=K_c, R=np.eye(3), center_mm=np.zeros(3), size_rc=c_spec.size_rc)

    mirror_center = np.array([0.0, 0.0, m.mirror_distance_mm])
    angle = np.deg2rad(m.return_angle_deg)
    back = np.array([0.0, np.sin(angle), -np.cos(angle)])  # towards +y (down in the image): below the beam
    focal_point = mirror_center + (m.focal_distance_mm - m.mirror_distance_mm) * back
    # Central virtual projector: reflection of P in the mirror that sends the axis to F.
    axis = np.array([0.0, 0.0, 1.0])
    n0 = axis - back
    n0 /= np.linalg.norm(n0)
    c0 = -2.0 * np.dot(-mirror_center, n0) * n0  # reflection of the origin in the plane (mirror_center, n0)
    normal = (focal_point - c0) / np.linalg.norm(focal_point - c0)
    e1 = np.cross(normal, [0.0, 1.0, 0.0]); e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)

    regions = _grid_regions(p_spec.size_rc, m.grid_rc, border_px=m.border_px, gap_px=m.gap_px)
    centre_px = np.array([(p_spec.size_rc[1] - 1) / 2.0, (p_spec.size_rc[0] - 1) / 2.0])
    scale = 2.0 * m.mirror_distance_mm / K_p[0, 0]
    radius = m.aperture_radius_mm

    def centre_at(ab_):
        # on the aperture plane through c0, or on the sphere of ``radius`` through c0 whose
        # centre lies towards F on the axis (curved layout; radius = focal distance: centred on F)
        sag = 0.0
        if radius is not None:
            r2 = radius ** 2 - ab_[0] ** 2 - ab_[1] ** 2
            if r2 <= 0:
                raise SacError("mirror_array.aperture_radius_mm is smaller than the aperture")
            sag = radius - np.sqrt(r2)
        return c0 + ab_[0] * e1 + ab_[1] * e2 + sag * normal
    virtual_projectors, mirrors = [], []
    for region in regions:
        target = _region_center_cr(region)
        ab = (target - centre_px) * scale * np.array([-1.0, 1.0])

        def residual(ab_):
            virtual, _ = _bisector_reflection(projector, centre_at(ab_))
            return virtual.project(focal_point)[0] - target

        for _ in range(30):
            r = residual(ab)
            if np.max(np.abs(r)) < 1e-9:
                break
            J = np.empty((2, 2))
            for k in range(2):
                step = np.zeros(2); step[k] = 1e-4
                J[:, k] = (residual(ab + step) - r) / 1e-4
            ab = ab - np.linalg.solve(J, r)
        if np.max(np.abs(residual(ab))) > 1e-6:
            raise SacError("mirror layout did not converge; check mirror_array distances and angle")
        virtual, plane = _bisector_reflection(projector, centre_at(ab))
        virtual_projectors.append(virtual)
        mirrors.append(plane)

    cam_from_proj = K_c @ np.linalg.inv(K_p)
    projectors, cameras = [], []
    for k, (virtual, region, plane) in enumerate(zip(virtual_projectors, regions, mirrors)):
        error = np.linalg.norm(focal_point - virtual.center_mm) - m.focal_distance_mm
        projectors.append(TrueDevice(PinholeDevice(virtual.K, virtual.R, virtual.t, virtual.size_rc, f"P{k}"),
                                     0, region, None, float(error)))
        virtual_cam = reflect_device(camera, plane_point_mm=plane[0], plane_normal=plane[1], name=f"C{k}")
        row0, col0, rows, cols = region
        corners = np.array([[col0, row0, 1.0], [col0 + cols, row0 + rows, 1.0]]) @ cam_from_proj.T
        c_lo = np.clip(np.ceil(corners[0, :2] / corners[0, 2]), 0, None).astype(int)
        c_hi = np.floor(corners[1, :2] / corners[1, 2]).astype(int)
        c_hi = np.minimum(c_hi, [c_spec.size_rc[1], c_spec.size_rc[0]])
        cam_region = (int(c_lo[1]), int(c_lo[0]), int(c_hi[1] - c_lo[1]), int(c_hi[0] - c_lo[0]))
        if cam_region[2] < 8 or cam_region[3] < 8:
            raise SacError(f"camera field does not cover mirror {k}; widen camera.fov_deg")
        cameras.append(TrueDevice(virtual_cam, 0, cam_region, k, float(error)))

    frame_id = {}
    if spec.frame_id_bits and m.border_px >= 4:
        bits = spec.frame_id_bits
        cell = m.border_px
        width = (bits + 2) * cell
        proj_rc = [0, (p_spec.size_rc[1] - width) // 2, cell, width]
        lo = np.array([proj_rc[1], proj_rc[0], 1.0]) @ cam_from_proj.T
        hi = np.array([proj_rc[1] + width, proj_rc[0] + cell, 1.0]) @ cam_from_proj.T
        cam_rc = [int(np.ceil(lo[1])), int(np.ceil(lo[0])), int(hi[1] - np.ceil(lo[1])), int(hi[0] - np.ceil(lo[0]))]
        frame_id = {"projector_rc": proj_rc, "camera_rc": cam_rc, "bits": bits}
    aperture = np.mean([p.device.center_mm for p in projectors], axis=0)
    return projectors, cameras, focal_point, normal, e1, aperture, frame_id, tuple(mirrors)


def _device_array(spec: RigSpec):
    d = spec.device_array
    p_spec, c_spec = spec.projector, spec.camera
    focal_point = np.array([0.0, 0.0, d.focal_distance_mm])
    normal = np.array([0.0, 0.0, 1.0])
    e1 = np.array([1.0, 0.0, 0.0])

    def grid(grid_rc, offset):
        rows, cols = grid_rc
        return [np.array([(j - (cols - 1) / 2.0) * d.pitch_mm + offset[0],
                          (i - (rows - 1) / 2.0) * d.pitch_mm + offset[1], 0.0])
                for i in range(rows) for j in range(cols)]

    K_p = intrinsics_from_fov(size_rc=p_spec.size_rc, fov_deg=p_spec.fov_deg)
    K_c = intrinsics_from_fov(size_rc=c_spec.size_rc, fov_deg=c_spec.fov_deg)
    full_p = (0, 0, *p_spec.size_rc)
    full_c = (0, 0, *c_spec.size_rc)
    projectors = [TrueDevice(PinholeDevice.at(K=K_p, R=look_at(eye=c, target=focal_point), center_mm=c,
                                              size_rc=p_spec.size_rc, name=f"P{k}"), k, full_p)
                  for k, c in enumerate(grid(d.projector_grid_rc, (0.0, 0.0)))]
    cam_centres = ([p.device.center_mm for p in projectors] if d.coaxial
                   else grid(d.camera_grid_rc, d.camera_offset_mm))
    cameras = [TrueDevice(PinholeDevice.at(K=K_c, R=look_at(eye=c, target=focal_point), center_mm=c,
                                           size_rc=c_spec.size_rc, name=f"C{k}"), k, full_c,
                          k if d.coaxial else None)
               for k, c in enumerate(cam_centres)]
    aperture = np.mean([p.device.center_mm for p in projectors], axis=0)
    return projectors, cameras, focal_point, normal, e1, aperture, {}, ()


def build_rig(spec: RigSpec) -> RigGeometry:
    """The true geometry of ``spec``: reference plane, virtual projectors and cameras."""
    builder = _mirror_array if spec.kind == "mirror-array" else _device_array
    projectors, cameras, focal_point, normal, e1, aperture, frame_id, mirrors = builder(spec)
    # The reference grid's columns run with the devices' image columns, rows with their rows.
    col_axis = e1 - np.dot(e1, normal) * normal
    col_axis /= np.linalg.norm(col_axis)
    row_axis = np.cross(normal, col_axis)
    reference = ReferencePlane(focal_point, col_axis, row_axis, spec.ref_shape_rc, spec.ref_px_mm)
    count_p = 1 if spec.kind == "mirror-array" else len(projectors)
    count_c = 1 if spec.kind == "mirror-array" else len(cameras)
    return RigGeometry(
        spec=spec, reference=reference, projectors=tuple(projectors), cameras=tuple(cameras),
        projector_format=FrameFormat(count_p, spec.projector.size_rc, spec.projector.dtype),
        camera_format=FrameFormat(count_c, spec.camera.size_rc, "uint16",
                                  white_level=(1 << spec.camera.bit_depth) - 1),
        aperture_center_mm=aperture,
        focal_distance_mm=float(np.dot(focal_point - aperture, normal)),
        frame_id=frame_id, mirrors=mirrors)

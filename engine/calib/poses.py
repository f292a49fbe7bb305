"""Camera arrays and drones: a ``Calibration`` from posed photographs.

Pose formats read (the others in ``engine.calib.pose_formats``: COLMAP's binary model and
instant-ngp / nerfstudio ``transforms.json``):

- the AOS JSON (``{"images": [{"imagefile": ..., "M3x4": [[r11, r12, r13, t1], ...]}]}``, some
  numbers as strings), world -> camera extrinsics in OpenCV's convention (x right, y down,
  looking along +z); the intrinsics come from a field of view: the AOS renderer projects each
  view through ``glm::perspective(glm::radians(fovDegree), ...)`` (LFR/src/AOS.cpp), a
  symmetric frustum whose angle is the vertical field, onto a texture whose texel centres sit
  at ``(i + 0.5) / size``: square pixels, principal point on the image centre, array
  ``((cols - 1) / 2, (rows - 1) / 2)``;
- COLMAP's text model: a folder (or its ``images.txt``) with ``cameras.txt`` (PINHOLE,
  SIMPLE_PINHOLE, or a distortion model whose coefficients are all zero) and ``images.txt``
  (``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` then a line of 2-D points); its principal
  point counts from the image corner (``engine.calib.pose_core.colmap_camera``).

Every reader converts its format's pixel convention once, into sac's (array pixel centres at
integers, ``docs/conventions.md``), in ``engine.calib.pose_core``.

Every view becomes one virtual camera (and, so that the reference viewpoint is the mean of the
views, one virtual projector) of its own physical camera. The reference plane is a world plane
perpendicular to the mean viewing direction at ``--plane-distance`` from the mean centre, or
without it: AOS the ground ``z = 0`` its renderer focuses on, COLMAP the median depth of its
points), its grid axes follow the cameras' mean
image axes, its pixel is the median ground resolution, its centre the mean of where the optical
axes meet it. Each view's homography of that plane is exact (``K [r1 r2 r3 z + t]``) and its
centre's height above the plane is kept (``VirtualDevice.height_mm``), so ``at_depth`` refocuses
views that do not share an aperture plane exactly.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.base.frames import FrameFormat
from engine.calib.pose_core import (COLMAP_MODELS, MAX_VIEWS, POSE_JSON_MAX_BYTES, CameraPose,
                                    check_rotation, colmap_camera, finite, fov_intrinsics,
                                    json_views, rotation_from_quaternion)
from engine.calib.pose_formats import COLMAP_MAX_BYTES, read_colmap_binary, read_transforms_json
from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError
from engine.storage.json_reader import read_bytes, read_json

__all__ = ["CameraPose", "fov_intrinsics", "read_aos_poses", "read_colmap_poses", "read_poses",
           "reference_plane", "calibration_from_poses"]


def read_aos_poses(path) -> list[CameraPose]:
    """Poses of an AOS JSON file (intrinsics unknown: ``K`` None until ``--fov-deg``)."""
    _, views = json_views(Path(path), key="images", name_key="imagefile", matrix_key="M3x4",
                          rows=3, item="view")
    return [CameraPose(name, None, check_rotation(M[:, :3], what), M[:, 3]) for _, name, M, what in views]


def _colmap_lines(path: Path) -> list[tuple[int, str]]:
    text = read_bytes(path, what="COLMAP model", max_bytes=COLMAP_MAX_BYTES)
    try:
        decoded = text.decode("utf-8")
    except UnicodeDecodeError:
        raise SacError(f"COLMAP model {path}: not UTF-8 text (a binary model is cameras.bin/images.bin)") from None
    return [(n + 1, line.strip()) for n, line in enumerate(decoded.splitlines())]


def _declared_count(lines, label: str) -> int | None:
    """The ``# Number of <label>: N`` COLMAP writes in its header, or None."""
    for _, line in lines:
        match = re.match(rf"#\s*Number of {label}\s*:\s*(\d+)", line)
        if match:
            return int(match.group(1))
    return None


def read_colmap_poses(path) -> list[CameraPose]:
    """Poses and intrinsics of a COLMAP text model (folder or its ``images.txt``).

    A model shorter than its header's ``# Number of images`` (a truncated copy) is refused,
    not refocused with the views that survived.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    cameras = {}
    camera_lines = _colmap_lines(folder / "cameras.txt")
    for n, line in camera_lines:
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        what = f"{folder / 'cameras.txt'} line {n}"
        if len(parts) < 4 or parts[1] not in COLMAP_MODELS:
            raise SacError(f"{what}: camera model must be one of {', '.join(COLMAP_MODELS)} "
                           f"(got {parts[1] if len(parts) > 1 else line!r})")
        cameras[parts[0]] = colmap_camera(parts[1], parts[2:], what)
    declared = _declared_count(camera_lines, "cameras")
    if declared is not None and declared != len(cameras):
        raise SacError(f"{folder / 'cameras.txt'}: its header says {declared} cameras, it holds "
                       f"{len(cameras)} (truncated?)")
    poses = []
    image_lines = _colmap_lines(folder / "images.txt")
    lines = [(n, line) for n, line in image_lines if not line.startswith("#")]
    # each image is one pose line followed by one (possibly empty) line of 2-D points
    for (n, line) in lines[0::2]:
        if not line:
            continue
        parts = line.split()
        what = f"{folder / 'images.txt'} line {n}"
        if len(parts) < 10:
            raise SacError(f"{what}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME")
        q, t = finite(parts[1:5], what), finite(parts[5:8], what)
        if parts[8] not in cameras:
            raise SacError(f"{what}: camera {parts[8]} is not in cameras.txt")
        K, size = cameras[parts[8]]
        poses.append(CameraPose(" ".join(parts[9:]), K, rotation_from_quaternion(q, what), t, size))
        if len(poses) > MAX_VIEWS:
            raise SacError(f"{folder / 'images.txt'}: more than {MAX_VIEWS} images; refocus a subset")
    if not poses:
        raise SacError(f"COLMAP model {folder}: images.txt holds no image")
    declared = _declared_count(image_lines, "images")
    if declared is not None and declared != len(poses):
        raise SacError(f"{folder / 'images.txt'}: its header says {declared} images, it holds "
                       f"{len(poses)} (truncated?)")
    return poses


def read_poses(path) -> tuple[list[CameraPose], str]:
    """(poses, format) from an AOS JSON file, a ``transforms.json`` (instant-ngp / nerfstudio)
    or a COLMAP model (text or binary; binary first when a folder holds both, as in COLMAP)."""
    path = Path(path)
    if not path.exists():
        raise SacError(f"pose file not found: {path}")
    folder = path if path.is_dir() else path.parent
    if path.name in ("images.bin", "cameras.bin") or (path.is_dir() and (folder / "images.bin").is_file()):
        return read_colmap_binary(folder), "colmap"
    if path.is_dir() or path.name in ("images.txt", "cameras.txt"):
        return read_colmap_poses(path), "colmap"
    if path.suffix.lower() == ".json":
        if "frames" in read_json(path, what="pose", max_bytes=POSE_JSON_MAX_BYTES):
            return read_transforms_json(path), "transforms"
        return read_aos_poses(path), "aos"
    raise SacError(f"{path}: poses must be an AOS or transforms.json file or a COLMAP model "
                   "(folder with cameras.txt/images.txt or cameras.bin/images.bin)")


@dataclass(frozen=True)
class ReferencePlane:
    """A world plane ``normal . X = offset`` (normal towards the cameras) with grid axes."""

    origin: np.ndarray  # world point of reference pixel (0, 0)
    col_axis: np.ndarray  # unit world vectors along the grid's columns and rows
    row_axis: np.ndarray
    normal: np.ndarray
    px: float  # world units per reference pixel
    shape_rc: tuple[int, int]


def _in_plane(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    v = v - (v @ normal) * normal
    norm = np.linalg.norm(v)
    if norm < 1e-9:
        raise SacError("the cameras look straight along the reference plane's axes; cannot "
                       "orient the reference grid")
    return v / norm


def reference_plane(poses: list[CameraPose], *, point, normal, ref_px=None, ref_shape_rc=None
                    ) -> ReferencePlane:
    """The reference grid on the world plane through ``point`` with ``normal``.

    The normal is turned towards the cameras; the grid's columns and rows follow the cameras'
    mean image axes; ``ref_px`` (world units) defaults to the median ground resolution,
    ``ref_shape_rc`` to the first view's image size; the grid is centred where the optical
    axes meet the plane, on average.
    """
    point, n = np.asarray(point, float), np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    centres = np.array([p.center for p in poses])
    heights = (centres - point) @ n
    if np.all(heights < 0):
        n, heights = -n, -heights
    if not np.all(heights > 0):
        bad = poses[int(np.argmin(heights))].name
        raise SacError(f"view {bad!r} is on the other side of the reference plane from the rest")
    col_axis = _in_plane(np.mean([p.R[0] for p in poses], axis=0), n)
    row_axis = _in_plane(np.mean([p.R[1] for p in poses], axis=0), n)
    row_axis = _in_plane(row_axis - (row_axis @ col_axis) * col_axis, n)
    hits = []
    for p, h in zip(poses, heights):
        axis = p.R[2]  # the optical axis in world coordinates
        along = -(axis @ n)
        hits.append(p.center + axis * (h / along) if along > 1e-6 else p.center - h * n)
    centre = np.mean(hits, axis=0)
    if ref_px is None:
        ref_px = float(np.median([h / p.K[0, 0] for p, h in zip(poses, heights)]))
    rows, cols = ref_shape_rc if ref_shape_rc is not None else poses[0].size_rc
    origin = centre - ((cols - 1) / 2.0) * ref_px * col_axis - ((rows - 1) / 2.0) * ref_px * row_axis
    return ReferencePlane(origin, col_axis, row_axis, n, float(ref_px), (int(rows), int(cols)))


def calibration_from_poses(poses: list[CameraPose], plane: ReferencePlane, *, units_mm: float,
                           dtype: str = "uint8", name: str = "poses") -> Calibration:
    """One virtual camera (and projector) per posed view, registered to ``plane`` exactly.

    ``units_mm``: millimetres per world unit (1000 for poses in metres). Every view must have
    intrinsics and the same image size.
    """
    sizes = {p.size_rc for p in poses}
    if len(sizes) != 1 or None in sizes:
        raise SacError(f"views must share one image size, got {sorted(s for s in sizes if s)}")
    size_rc = sizes.pop()
    G = np.column_stack([plane.col_axis * plane.px, plane.row_axis * plane.px, plane.origin])
    devices = []
    for k, p in enumerate(poses):
        H = p.K @ np.column_stack([p.R @ G[:, 0], p.R @ G[:, 1], p.R @ G[:, 2] + p.t])
        rel = p.center - plane.origin
        foot = np.array([rel @ plane.col_axis, rel @ plane.row_axis]) / plane.px
        height = float(rel @ plane.normal) * units_mm
        devices.append(VirtualDevice(Path(p.name).stem, k, (0, 0, *size_rc), H / H[2, 2], foot,
                                     None, height))
    fmt = FrameFormat(len(devices), tuple(size_rc), dtype)
    focal = float(np.mean([d.height_mm for d in devices]))
    return Calibration(name, plane.shape_rc, plane.px * units_mm, focal, tuple(devices),
                       tuple(devices), fmt, fmt, source="poses")

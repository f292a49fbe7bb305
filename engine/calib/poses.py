"""Camera arrays and drones: a ``Calibration`` from posed photographs.

Pose formats read (the others in ``engine.calib.pose_formats``: COLMAP's binary model and
instant-ngp / nerfstudio ``transforms.json``):

- the AOS JSON (``{"images": [{"imagefile": ..., "M3x4": [[r11, r12, r13, t1], ...]}]}``, some
  numbers as strings), world -> camera extrinsics in OpenCV's convention (x right, y down,
  looking along +z); the intrinsics come from a field of view (square pixels, centred);
- COLMAP's text model: a folder (or its ``images.txt``) with ``cameras.txt`` (PINHOLE,
  SIMPLE_PINHOLE, or a distortion model whose coefficients are all zero) and ``images.txt``
  (``IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`` then a line of 2-D points).

Every view becomes one virtual camera (and, so that the reference viewpoint is the mean of the
views, one virtual projector) of its own physical camera. The reference plane is a world plane
(AOS: the ground ``z = 0`` its renderer focuses on; COLMAP: perpendicular to the mean viewing
direction, through the median depth of ``points3D.txt``), its grid axes follow the cameras' mean
image axes, its pixel is the median ground resolution, its centre the mean of where the optical
axes meet it. Each view's homography of that plane is exact (``K [r1 r2 r3 z + t]``) and its
centre's height above the plane is kept (``VirtualDevice.height_mm``), so ``at_depth`` refocuses
views that do not share an aperture plane exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError
from engine.storage.json_reader import read_json


@dataclass(frozen=True)
class CameraPose:
    """One posed view: ``x ~ K (R X + t)`` for world points X.

    ``K`` (3, 3), ``R`` (3, 3) world -> camera rotation, ``t`` (3,), ``size_rc`` (rows, cols)
    or None when the pose file does not say (then the image does); ``fov_x_deg`` the
    horizontal field when the file gives only that (``K`` None until the image's size is known).
    """

    name: str
    K: np.ndarray | None
    R: np.ndarray
    t: np.ndarray
    size_rc: tuple[int, int] | None = None
    fov_x_deg: float | None = None

    @property
    def center(self) -> np.ndarray:
        return -self.R.T @ self.t

    def with_intrinsics(self, K: np.ndarray, size_rc) -> "CameraPose":
        return CameraPose(self.name, np.asarray(K, float), self.R, self.t, tuple(size_rc))


def intrinsics_from_fov(size_rc, fov_deg: float) -> np.ndarray:
    """K of a centred pinhole with square pixels whose horizontal field is ``fov_deg``."""
    if not (isinstance(fov_deg, (int, float)) and 1.0 <= fov_deg <= 170.0):
        raise SacError(f"--fov-deg {fov_deg}: a field of view must lie within 1..170 degrees")
    rows, cols = size_rc
    f = (cols / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
    return np.array([[f, 0.0, cols / 2.0], [0.0, f, rows / 2.0], [0.0, 0.0, 1.0]])


def _finite(values, what: str) -> np.ndarray:
    try:
        arr = np.array([float(v) for v in values], float)
    except (TypeError, ValueError):
        raise SacError(f"{what}: not a number in {list(values)!r}") from None
    if not np.all(np.isfinite(arr)):
        raise SacError(f"{what}: non-finite number in {list(values)!r}")
    return arr


def _check_rotation(R: np.ndarray, what: str) -> np.ndarray:
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or not np.linalg.det(R) > 0:
        raise SacError(f"{what}: the rotation is not orthonormal with determinant +1")
    return R


def json_views(path, *, key: str, name_key: str, matrix_key: str, rows: int, item: str):
    """``(data, [(entry, name, M (rows, 4), what), ...])`` of a JSON pose file holding a list
    ``key`` of views, each with a name and a ``rows`` x 4 matrix of finite numbers."""
    path = Path(path)
    data = read_json(path, what="pose")  # the hardened reader: size, depth, NaN, one line
    views = data.get(key)
    if not isinstance(views, list) or not views:
        raise SacError(f"pose file {path}: expected {{'{key}': [{{'{name_key}', '{matrix_key}'}}, ...]}}")
    out = []
    for i, entry in enumerate(views):
        if not isinstance(entry, dict) or name_key not in entry or matrix_key not in entry:
            raise SacError(f"pose file {path}: {item} {i} needs '{name_key}' and '{matrix_key}'")
        what = f"pose file {path.name}, {item} {i} ({entry.get(name_key)})"
        M = entry[matrix_key]
        if not isinstance(M, list) or len(M) != rows or not all(isinstance(r, list) and len(r) == 4 for r in M):
            raise SacError(f"{what}: {matrix_key} must be {rows} rows of 4 numbers")
        out.append((entry, str(entry[name_key]), np.array([_finite(row, what) for row in M]), what))
    return data, out


def read_aos_poses(path) -> list[CameraPose]:
    """Poses of an AOS JSON file (intrinsics unknown: ``K`` None)."""
    _, views = json_views(path, key="images", name_key="imagefile", matrix_key="M3x4", rows=3, item="view")
    return [CameraPose(name, None, _check_rotation(M[:, :3], what), M[:, 3]) for _, name, M, what in views]


def _rotation_from_quaternion(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# COLMAP camera models: the parameters that are focal lengths and principal point, and the
# distortion coefficients that must be zero for a pinhole.
_COLMAP_MODELS = {"SIMPLE_PINHOLE": (3, 0), "PINHOLE": (4, 0), "SIMPLE_RADIAL": (3, 1),
                  "RADIAL": (3, 2), "OPENCV": (4, 4), "FULL_OPENCV": (4, 8)}


def _colmap_lines(path: Path):
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SacError(f"COLMAP model: cannot read {path} ({exc.strerror or exc})") from None
    return [(n + 1, line.strip()) for n, line in enumerate(text.splitlines())]


def colmap_camera(model: str, values, what: str) -> tuple[np.ndarray, tuple[int, int]]:
    """``(K, (rows, cols))`` of a COLMAP camera: ``model`` and ``WIDTH HEIGHT PARAMS...``."""
    n_k, n_dist = _COLMAP_MODELS[model]
    values = _finite(values, what)
    if len(values) != 2 + n_k + n_dist:
        raise SacError(f"{what}: {model} takes {n_k + n_dist} parameters, got {len(values) - 2}")
    if np.any(values[2 + n_k:] != 0):
        raise SacError(f"{what}: lens distortion is not modelled; undistort the images first "
                       "(colmap image_undistorter) and use its PINHOLE model")
    cols, rows = int(values[0]), int(values[1])
    k = values[2:2 + n_k]
    fx, fy, cx, cy = (k[0], k[0], k[1], k[2]) if n_k == 3 else tuple(k)
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), (rows, cols)


def read_colmap_poses(path) -> list[CameraPose]:
    """Poses and intrinsics of a COLMAP text model (folder or its ``images.txt``)."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    cameras = {}
    for n, line in _colmap_lines(folder / "cameras.txt"):
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        what = f"{folder / 'cameras.txt'} line {n}"
        if len(parts) < 4 or parts[1] not in _COLMAP_MODELS:
            raise SacError(f"{what}: camera model must be one of {', '.join(_COLMAP_MODELS)} "
                           f"(got {parts[1] if len(parts) > 1 else line!r})")
        cameras[parts[0]] = colmap_camera(parts[1], parts[2:], what)
    poses = []
    lines = [(n, line) for n, line in _colmap_lines(folder / "images.txt") if not line.startswith("#")]
    # each image is one pose line followed by one (possibly empty) line of 2-D points
    for (n, line) in lines[0::2]:
        if not line:
            continue
        parts = line.split()
        what = f"{folder / 'images.txt'} line {n}"
        if len(parts) < 10:
            raise SacError(f"{what}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME")
        q, t = _finite(parts[1:5], what), _finite(parts[5:8], what)
        if parts[8] not in cameras:
            raise SacError(f"{what}: camera {parts[8]} is not in cameras.txt")
        K, size = cameras[parts[8]]
        poses.append(CameraPose(" ".join(parts[9:]), K, _rotation_from_quaternion(q), t, size))
    if not poses:
        raise SacError(f"COLMAP model {folder}: images.txt holds no image")
    return poses


def read_poses(path) -> tuple[list[CameraPose], str]:
    """(poses, format) from an AOS JSON file, a ``transforms.json`` (instant-ngp / nerfstudio)
    or a COLMAP model (text or binary; binary first when a folder holds both, as in COLMAP)."""
    from engine.calib.pose_formats import read_colmap_binary, read_transforms_json

    path = Path(path)
    if not path.exists():
        raise SacError(f"pose file not found: {path}")
    folder = path if path.is_dir() else path.parent
    if path.name in ("images.bin", "cameras.bin") or (path.is_dir() and (folder / "images.bin").is_file()):
        return read_colmap_binary(folder), "colmap"
    if path.is_dir() or path.name in ("images.txt", "cameras.txt"):
        return read_colmap_poses(path), "colmap"
    if path.suffix.lower() == ".json":
        if "frames" in read_json(path, what="pose"):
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

"""More pose files users have: COLMAP's binary model and the ``transforms.json`` of
instant-ngp / nerfstudio (``engine.calib.poses.read_poses`` picks the reader).

COLMAP binary (https://colmap.github.io/format.html, little endian; the layout of COLMAP's own
``scripts/python/read_write_model.py``):

- ``cameras.bin``: uint64 count, then per camera int32 id, int32 model id, uint64 width,
  uint64 height, the model's doubles;
- ``images.bin``: uint64 count, then per image int32 id, 4 doubles ``qw qx qy qz``, 3 doubles
  ``tx ty tz``, int32 camera id, the name NUL-terminated, uint64 number of 2-D points and
  that many (double x, double y, int64 point id);
- ``points3D.bin``: uint64 count, then per point uint64 id, 3 doubles xyz, 3 uint8 rgb,
  double error, uint64 track length and that many (int32 image id, int32 point index).

``transforms.json``: ``frames`` of ``{"file_path", "transform_matrix"}`` (4x4 camera -> world
in OpenGL's convention: x right, y up, looking along -z), intrinsics ``fl_x fl_y cx cy w h``
at the top or per frame, or only ``camera_angle_x`` (the horizontal field in radians, as the
NeRF synthetic scenes give it; the image supplies the size). Its pixel coordinates count from
the image corner: nerfstudio's ``Cameras.get_image_coords(pixel_offset=0.5)`` puts pixel ``i``
at ``i + 0.5`` ("Defaults to center of pixel (0.5)"), instant-ngp's principal point defaults
to ``0.5`` of the resolution; without ``cx`` the principal point is the image centre ``w / 2``
(nerfstudio), as with ``camera_angle_x`` (``focal = 0.5 w / tan(0.5 camera_angle_x)``). So
``cx, cy`` convert by -0.5, as COLMAP's do (``engine.calib.pose_core.array_intrinsics``).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

from engine.calib.pose_core import (MAX_VIEWS, CameraPose, array_intrinsics,
                                    check_rotation, colmap_camera, finite, image_size, json_views,
                                    rotation_from_quaternion)
from engine.errors import SacError
from engine.storage.json_reader import read_bytes

# A COLMAP model of MAX_VIEWS images with their 2-D points stays well under this.
COLMAP_MAX_BYTES = 512 * 2**20

# COLMAP's model ids and their parameter counts (only the pinhole-compatible ones are read;
# colmap_camera refuses non-zero distortion)
_MODEL_IDS = {0: ("SIMPLE_PINHOLE", 3), 1: ("PINHOLE", 4), 2: ("SIMPLE_RADIAL", 4), 3: ("RADIAL", 5),
              4: ("OPENCV", 8), 6: ("FULL_OPENCV", 12)}


class _Reader:
    """Little-endian fields of one binary file; running out is one clear line."""

    def __init__(self, path: Path):
        self.path = path
        self.data = read_bytes(path, what="COLMAP model", max_bytes=COLMAP_MAX_BYTES)
        self.at = 0

    def take(self, fmt: str):
        size = struct.calcsize("<" + fmt)
        if self.at + size > len(self.data):
            raise SacError(f"{self.path}: truncated at byte {self.at} (not a COLMAP binary model?)")
        values = struct.unpack_from("<" + fmt, self.data, self.at)
        self.at += size
        return values

    def count(self, what: str, *, high: int | None = None) -> int:
        """A uint64 count that fits in what is left of the file (and under ``high``)."""
        (n,) = self.take("Q")
        if high is not None and n > high:
            raise SacError(f"{self.path}: {n} {what}; at most {high} are read")
        if n > len(self.data) - self.at:  # every item takes at least one byte
            raise SacError(f"{self.path}: {n} {what} cannot fit in the file (truncated?)")
        return n

    def skip(self, count: int, item_bytes: int, what: str):
        if count < 0 or self.at + count * item_bytes > len(self.data):
            raise SacError(f"{self.path}: {what} run past the end of the file (truncated?)")
        self.at += count * item_bytes

    def name(self) -> str:
        end = self.data.find(b"\0", self.at)
        if end < 0:
            raise SacError(f"{self.path}: an image name has no end (truncated?)")
        text = self.data[self.at:end].decode("utf-8", errors="replace")
        self.at = end + 1
        return text


def read_colmap_binary(folder) -> list[CameraPose]:
    """Poses and intrinsics of a COLMAP binary model (``cameras.bin`` and ``images.bin``)."""
    folder = Path(folder)
    cams = _Reader(folder / "cameras.bin")
    cameras = {}
    for i in range(cams.count("cameras", high=MAX_VIEWS)):
        cam_id, model, width, height = cams.take("iiQQ")
        what = f"{cams.path} camera {cam_id}"
        if model not in _MODEL_IDS:
            raise SacError(f"{what}: camera model id {model} is not a pinhole model "
                           f"({', '.join(name for name, _ in _MODEL_IDS.values())} are read)")
        name, n = _MODEL_IDS[model]
        cameras[cam_id] = colmap_camera(name, [width, height, *cams.take("d" * n)], what)
    imgs = _Reader(folder / "images.bin")
    poses = []
    for i in range(imgs.count("images", high=MAX_VIEWS)):
        image_id, *qt, cam_id = imgs.take("idddddddi")
        name = imgs.name()
        (points,) = imgs.take("Q")
        imgs.skip(points, 24, f"image {image_id}'s 2-D points")
        what = f"{imgs.path} image {image_id} ({name[:80]})"
        q, t = finite(qt[:4], what), finite(qt[4:], what)
        if cam_id not in cameras:
            raise SacError(f"{what}: camera {cam_id} is not in cameras.bin")
        K, size = cameras[cam_id]
        poses.append(CameraPose(name, K, rotation_from_quaternion(q, what), t, size))
    if not poses:
        raise SacError(f"COLMAP model {folder}: images.bin holds no image")
    return poses


def read_colmap_points(folder) -> np.ndarray | None:
    """(N, 3) points of ``points3D.bin`` or ``points3D.txt`` in ``folder`` (binary first, as
    COLMAP prefers it), None when neither is there or it holds no point."""
    folder = Path(folder)
    xyz = []
    if (folder / "points3D.bin").is_file():
        pts = _Reader(folder / "points3D.bin")
        for _ in range(pts.count("points")):
            _, x, y, z, _, _, _, _, track = pts.take("QdddBBBdQ")
            pts.skip(track, 8, "a point's track")
            xyz.append((x, y, z))
    elif (folder / "points3D.txt").is_file():
        text = read_bytes(folder / "points3D.txt", what="COLMAP model", max_bytes=COLMAP_MAX_BYTES)
        for n, line in enumerate(text.decode("utf-8", errors="replace").splitlines()):
            parts = line.split()
            if parts and not line.startswith("#") and len(parts) >= 4:
                xyz.append(finite(parts[1:4], f"{folder / 'points3D.txt'} line {n + 1}"))
    if not xyz:
        return None
    xyz = np.asarray(xyz, float)
    return xyz[np.all(np.isfinite(xyz), axis=1)]


# OpenGL camera axes (x right, y up, looking along -z) -> OpenCV's (x right, y down, along +z)
_GL_TO_CV = np.diag([1.0, -1.0, -1.0])


def _intrinsics(view, top, what: str):
    """(K or None, size_rc or None, fov_x_deg or None) of a frame (its own keys first)."""
    def get(key):
        return view.raw(key) if view.has(key) else top.get(key)

    for key in ("k1", "k2", "k3", "k4", "p1", "p2"):
        if get(key) not in (None, 0, 0.0):
            raise SacError(f"{what}: lens distortion ({key}) is not modelled; undistort the "
                           "images first")
    size = None
    if get("w") is not None or get("h") is not None:
        size = image_size(get("w"), get("h"), what)
    if get("fl_x") is not None:
        fx = get("fl_x")
        fy = get("fl_y") if get("fl_y") is not None else fx
        if size is None and (get("cx") is None or get("cy") is None):
            raise SacError(f"{what}: fl_x without w/h or cx/cy: the principal point is unknown")
        # nerfstudio's default principal point is the image centre, w / 2 from the corner
        cx = get("cx") if get("cx") is not None else size[1] / 2.0
        cy = get("cy") if get("cy") is not None else size[0] / 2.0
        K = array_intrinsics(fx, fy, cx, cy, size_rc=size, what=what,
                             names=("fl_x", "fl_y", "cx", "cy"))
        return K, size, None
    if get("camera_angle_x") is not None:
        angle = finite([get("camera_angle_x")], f"{what} camera_angle_x")[0]
        if not 0.0 < angle < math.pi:
            raise SacError(f"{what} camera_angle_x={angle:g} rad must lie within (0, pi)")
        return None, size, math.degrees(angle)
    return None, size, None


def read_transforms_json(path) -> list[CameraPose]:
    """Poses of an instant-ngp / nerfstudio ``transforms.json`` (see the module docstring)."""
    data, views = json_views(Path(path), key="frames", name_key="file_path",
                             matrix_key="transform_matrix", rows=4, item="frame")
    poses = []
    for view, name, M, what in views:
        if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0]):
            raise SacError(f"{what}: transform_matrix's last row must be 0 0 0 1")
        cam_to_world = check_rotation(M[:3, :3], what) @ _GL_TO_CV
        R = cam_to_world.T
        K, size, fov = _intrinsics(view, data, what)  # none at all: --fov-deg must give them
        poses.append(CameraPose(name, K, R, -R @ M[:3, 3], size, fov))
    return poses

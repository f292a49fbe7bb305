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
NeRF synthetic scenes give it; the image supplies the size).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

from engine.calib.poses import (CameraPose, _check_rotation, _finite, _rotation_from_quaternion,
                                colmap_camera, json_views)
from engine.errors import SacError

# COLMAP's model ids and their parameter counts (only the pinhole-compatible ones are read;
# colmap_camera refuses non-zero distortion)
_MODEL_IDS = {0: ("SIMPLE_PINHOLE", 3), 1: ("PINHOLE", 4), 2: ("SIMPLE_RADIAL", 4), 3: ("RADIAL", 5),
              4: ("OPENCV", 8), 6: ("FULL_OPENCV", 12)}


class _Reader:
    """Little-endian fields of one binary file; running out is one clear line."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.data = path.read_bytes()
        except OSError as exc:
            raise SacError(f"COLMAP model: cannot read {path} ({exc.strerror or exc})") from None
        self.at = 0

    def take(self, fmt: str):
        size = struct.calcsize("<" + fmt)
        if self.at + size > len(self.data):
            raise SacError(f"{self.path}: truncated at byte {self.at} (not a COLMAP binary model?)")
        values = struct.unpack_from("<" + fmt, self.data, self.at)
        self.at += size
        return values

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
    (count,) = cams.take("Q")
    for i in range(count):
        cam_id, model, width, height = cams.take("iiQQ")
        what = f"{cams.path} camera {cam_id}"
        if model not in _MODEL_IDS:
            raise SacError(f"{what}: camera model id {model} is not a pinhole model "
                           f"({', '.join(name for name, _ in _MODEL_IDS.values())} are read)")
        name, n = _MODEL_IDS[model]
        cameras[cam_id] = colmap_camera(name, [width, height, *cams.take("d" * n)], what)
    imgs = _Reader(folder / "images.bin")
    poses = []
    (count,) = imgs.take("Q")
    for i in range(count):
        image_id, *qt, cam_id = imgs.take("idddddddi")
        name = imgs.name()
        (points,) = imgs.take("Q")
        imgs.skip(points, 24, f"image {image_id}'s 2-D points")
        what = f"{imgs.path} image {image_id} ({name})"
        q, t = _finite(qt[:4], what), _finite(qt[4:], what)
        if cam_id not in cameras:
            raise SacError(f"{what}: camera {cam_id} is not in cameras.bin")
        K, size = cameras[cam_id]
        poses.append(CameraPose(name, K, _rotation_from_quaternion(q), t, size))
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
        (count,) = pts.take("Q")
        for _ in range(count):
            _, x, y, z, _, _, _, _, track = pts.take("QdddBBBdQ")
            pts.skip(track, 8, "a point's track")
            xyz.append((x, y, z))
    elif (folder / "points3D.txt").is_file():
        for line in (folder / "points3D.txt").read_text(encoding="utf-8").splitlines():
            parts = line.split()
            if parts and not line.startswith("#") and len(parts) >= 4:
                xyz.append(_finite(parts[1:4], f"{folder / 'points3D.txt'}"))
    if not xyz:
        return None
    xyz = np.asarray(xyz, float)
    return xyz[np.all(np.isfinite(xyz), axis=1)]


# OpenGL camera axes (x right, y up, looking along -z) -> OpenCV's (x right, y down, along +z)
_GL_TO_CV = np.diag([1.0, -1.0, -1.0])


def _intrinsics(entry: dict, top: dict, what: str):
    """(K or None, size_rc or None, fov_x_deg or None) of a frame (its own keys first)."""
    get = lambda key: entry.get(key, top.get(key))
    for key in ("k1", "k2", "k3", "k4", "p1", "p2"):
        if get(key) not in (None, 0, 0.0):
            raise SacError(f"{what}: lens distortion ({key}) is not modelled; undistort the "
                           "images first")
    size = None
    if get("w") is not None or get("h") is not None:
        w, h = _finite([get("w"), get("h")], f"{what} (w, h)")
        size = (int(h), int(w))
    if get("fl_x") is not None:
        fx = _finite([get("fl_x")], what)[0]
        fy = _finite([get("fl_y") if get("fl_y") is not None else fx], what)[0]
        if size is None and (get("cx") is None or get("cy") is None):
            raise SacError(f"{what}: fl_x without w/h or cx/cy: the principal point is unknown")
        cx = _finite([get("cx") if get("cx") is not None else size[1] / 2.0], what)[0]
        cy = _finite([get("cy") if get("cy") is not None else size[0] / 2.0], what)[0]
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), size, None
    if get("camera_angle_x") is not None:
        angle = _finite([get("camera_angle_x")], what)[0]
        return None, size, math.degrees(angle)
    return None, size, None


def read_transforms_json(path) -> list[CameraPose]:
    """Poses of an instant-ngp / nerfstudio ``transforms.json`` (see the module docstring)."""
    data, views = json_views(path, key="frames", name_key="file_path", matrix_key="transform_matrix",
                             rows=4, item="frame")
    poses = []
    for entry, name, M, what in views:
        if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0]):
            raise SacError(f"{what}: transform_matrix's last row must be 0 0 0 1")
        cam_to_world = _check_rotation(M[:3, :3], what) @ _GL_TO_CV
        R = cam_to_world.T
        K, size, fov = _intrinsics(entry, data, what)  # none at all: --fov-deg must give them
        poses.append(CameraPose(name, K, R, -R @ M[:3, 3], size, fov))
    return poses

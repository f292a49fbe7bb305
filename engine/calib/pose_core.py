"""What every pose reader shares: the posed view, the one pixel convention, checked numbers.

Pixel convention (``docs/conventions.md``): sac's pixel coordinates are array coordinates, the
centre of array pixel ``[r, c]`` at ``(col, row) = (c, r)`` (OpenCV's ``warpPerspective`` and
``remap`` sample there). The pose formats count from the image's corner instead, with the
centre of the first pixel at ``(0.5, 0.5)`` (COLMAP, nerfstudio, instant-ngp; the AOS renderer's
texture coordinates): their principal point ``(cx, cy)`` is array ``(cx - 0.5, cy - 0.5)``.
Each reader converts once, here (:func:`array_intrinsics`, :func:`fov_intrinsics`), and nothing
downstream knows the format's convention.

Every number a pose file gives goes through :func:`finite` (bounded, finite, one line naming
the field), every view list through :func:`view_fields` (``engine.storage``'s ``Fields`` with
the view-count limit), before any work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from engine.errors import SacError
from engine.geometry.pinhole import intrinsics_from_fov
from engine.storage.fields import Fields
from engine.storage.json_reader import read_json
from engine.storage.limits import MAX_SIDE_PX, check_number

# The formats' pixel centres sit half a pixel from their integer coordinates.
CORNER_ORIGIN_OFFSET_PX = 0.5
# More views than any drone flight or camera array sac refocuses (the AOS F0 flight has 764,
# the Stanford array 128); the frames are held in memory, so the count is capped before a
# single image is read (a 100000-frame transforms.json is refused at once).
MAX_VIEWS = 4096
# A JSON pose file of MAX_VIEWS views with per-view intrinsics is ~3 MB; the hardened reader
# parses ~2 MB/s, so a larger file is refused by its size before it is parsed.
POSE_JSON_MAX_BYTES = 8 * 2**20
# World coordinates of a pose (translations, centres): 1e9 units is a million km in metres.
MAX_POSE_COORDINATE = 1.0e9
FOV_RANGE_DEG = (0.1, 170.0)  # the fields of view a focal length may give


@dataclass(frozen=True)
class CameraPose:
    """One posed view: ``x ~ K (R X + t)`` for world points X, ``x`` in array pixels.

    ``K`` (3, 3) in sac's convention (array pixel centres at integers), ``R`` (3, 3) world ->
    camera rotation, ``t`` (3,), ``size_rc`` (rows, cols) or None when the pose file does not
    say (then the image does); ``fov_x_deg`` the horizontal field when the file gives only that
    (``K`` None until the image's size is known).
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


def finite(values, what: str, *, bound: float = MAX_POSE_COORDINATE) -> np.ndarray:
    """The numbers ``values`` (numbers or numeric strings, as AOS writes some) as a float array,
    or one ``SacError`` naming ``what`` if one is not a finite number within +-``bound``."""
    try:
        arr = np.array([float(v) if not isinstance(v, bool) else math.nan for v in values], float)
    except (TypeError, ValueError, OverflowError):
        raise SacError(f"{what}: not a number in {list(values)!r}"[:300]) from None
    if not np.all(np.isfinite(arr)):
        raise SacError(f"{what}: non-finite number in {list(values)!r}"[:300])
    if np.any(np.abs(arr) > bound):
        raise SacError(f"{what}: {float(np.max(np.abs(arr))):g} is beyond +-{bound:g} (pose "
                       "numbers are world units, angles or pixels)")
    return arr


def check_rotation(R: np.ndarray, what: str) -> np.ndarray:
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or not np.linalg.det(R) > 0:
        raise SacError(f"{what}: the rotation is not orthonormal with determinant +1")
    return R


def rotation_from_quaternion(q, what: str) -> np.ndarray:
    """World -> camera rotation of a unit quaternion ``(w, x, y, z)`` (Hamilton, COLMAP's
    ``QW QX QY QZ``); a quaternion far from unit length is refused, not normalised blindly."""
    q = np.asarray(q, float)
    norm = float(np.linalg.norm(q))
    if not abs(norm - 1.0) <= 1e-3:
        raise SacError(f"{what}: the quaternion QW QX QY QZ has length {norm:g}, not 1")
    w, x, y, z = q / norm
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def image_size(cols, rows, what: str) -> tuple[int, int]:
    """(rows, cols) of a pose file's image size, whole pixels within the side limit."""
    size = []
    for name, value in (("width", cols), ("height", rows)):
        value = check_number(value, name=f"{what} {name}", low=2, high=MAX_SIDE_PX, unit="px")
        if not float(value).is_integer():
            raise SacError(f"{what} {name}: {value!r} is not a whole number of pixels")
        size.append(int(value))
    return size[1], size[0]


def check_focal(f: float, extent_px: int | None, what: str) -> float:
    """A focal length (px) > 0 whose field over ``extent_px`` lies within ``FOV_RANGE_DEG``."""
    f = float(check_number(f, name=what, positive=True, unit="px"))
    if extent_px is not None:
        fov = math.degrees(2.0 * math.atan(extent_px / (2.0 * f)))
        lo, hi = FOV_RANGE_DEG
        if not lo <= fov <= hi:
            raise SacError(f"{what}={f:g} px gives a {fov:.3g} deg field over {extent_px} px; "
                           f"expected {lo:g}..{hi:g} deg")
    return f


def array_intrinsics(fx, fy, cx, cy, *, size_rc, what: str, names=("fx", "fy", "cx", "cy")) -> np.ndarray:
    """K in sac's convention from a principal point counted from the image corner.

    Parameters
    ----------
    fx, fy : focal lengths, px.
    cx, cy : principal point with the image's corner at 0 and the first pixel's centre at 0.5
        (COLMAP, transforms.json); it must lie on the image, ``0 <= cx <= cols``.
    size_rc : (rows, cols) of the image, or None when the file does not say (checked later,
        against the image, by :func:`check_principal_point`).
    what, names : how the message names the source and its fields.

    Returns
    -------
    (3, 3) float64 with the principal point at ``(cx - 0.5, cy - 0.5)``.
    """
    rows, cols = size_rc if size_rc is not None else (None, None)
    fx = check_focal(fx, cols, f"{what} {names[0]}")
    fy = check_focal(fy, rows, f"{what} {names[1]}")
    cx = float(check_number(cx, name=f"{what} {names[2]}", unit="px"))
    cy = float(check_number(cy, name=f"{what} {names[3]}", unit="px"))
    K = np.array([[fx, 0.0, cx - CORNER_ORIGIN_OFFSET_PX], [0.0, fy, cy - CORNER_ORIGIN_OFFSET_PX],
                  [0.0, 0.0, 1.0]])
    if size_rc is not None:
        check_principal_point(K, size_rc, what, names=names[2:])
    return K


def check_principal_point(K: np.ndarray, size_rc, what: str, names=("cx", "cy")) -> None:
    """Refuse a principal point off the image (in the file's own corner-origin numbers)."""
    rows, cols = size_rc
    for name, value, extent in ((names[0], K[0, 2], cols), (names[1], K[1, 2], rows)):
        corner = value + CORNER_ORIGIN_OFFSET_PX
        if not 0.0 <= corner <= extent:
            raise SacError(f"{what} {name}={corner:g} px lies outside the image (0..{extent} px)")


def fov_intrinsics(size_rc, fov_deg: float, *, axis: str = "cols", what: str = "--fov-deg") -> np.ndarray:
    """K of a centred pinhole (square pixels) whose field along ``axis`` is ``fov_deg``.

    Centred means on the middle of the image: array ``((cols - 1) / 2, (rows - 1) / 2)``,
    which is ``(cols / 2, rows / 2)`` in the corner-origin convention of the formats
    (``engine.geometry.pinhole.intrinsics_from_fov``, the rigs' carrier of the same fact).
    """
    lo, hi = 1.0, FOV_RANGE_DEG[1]
    check_number(fov_deg, name=what, low=lo, high=hi, unit="deg")
    return intrinsics_from_fov(size_rc=tuple(size_rc), fov_deg=float(fov_deg), axis=axis)


def json_views(path, *, key: str, name_key: str, matrix_key: str, rows: int, item: str):
    """``(data, [(view Fields, name, M (rows, 4), what), ...])`` of a JSON pose file holding a
    list ``key`` of views, each with a name and a ``rows`` x 4 matrix of finite numbers, read
    through the hardened reader (size before parsing, depth, NaN) and ``Fields``."""
    data = read_json(path, what="pose", max_bytes=POSE_JSON_MAX_BYTES)
    out = []
    for i, view in enumerate(view_fields(data, path, key=key, name_key=name_key,
                                         matrix_key=matrix_key, item=item)):
        what = f"pose file {path.name}, {item} {i}"
        name = view_name(view, name_key, what)
        out.append((view, name, view_matrix(view, matrix_key, rows, f"{what} ({name[:80]})"), what))
    return data, out


def view_fields(data: dict, path, *, key: str, name_key: str, matrix_key: str, item: str) -> list[Fields]:
    """The views ``data[key]`` of a JSON pose file as ``Fields``, 1..MAX_VIEWS of them, each an
    object holding a name and a matrix."""
    if not isinstance(data, dict) or not isinstance(data.get(key), list) or not data[key]:
        raise SacError(f"pose file {path}: expected {{'{key}': [{{'{name_key}', '{matrix_key}'}}, ...]}}")
    views = Fields(data, f"pose file {path.name}").items(key, low=1, high=MAX_VIEWS)
    for i, view in enumerate(views):
        if not view.has(name_key) or not view.has(matrix_key):
            raise SacError(f"pose file {path}: {item} {i} needs '{name_key}' and '{matrix_key}'")
    return views


def view_matrix(view: Fields, key: str, rows: int, what: str) -> np.ndarray:
    """A ``rows`` x 4 matrix of finite numbers (numeric strings allowed, as AOS writes them)."""
    M = view.raw(key)
    if not isinstance(M, list) or len(M) != rows or not all(isinstance(r, list) and len(r) == 4 for r in M):
        raise SacError(f"{what}: {key} must be {rows} rows of 4 numbers")
    return np.array([finite(row, what) for row in M])


def view_name(view: Fields, key: str, what: str) -> str:
    """The image a view names: a non-empty string (``engine.storage.paths`` confines it)."""
    name = view.raw(key)
    if isinstance(name, (int, float)) and not isinstance(name, bool):
        name = str(name)  # AOS-style numbers as names are names
    if not isinstance(name, str) or not name.strip() or len(name) > 1024 or "\0" in name:
        raise SacError(f"{what}: {key} must be a non-empty file name, got {str(name)[:80]!r}")
    return name


# COLMAP camera models: the parameters that are focal lengths and principal point, and the
# distortion coefficients that must be zero for a pinhole (https://colmap.github.io/cameras.html).
COLMAP_MODELS = {"SIMPLE_PINHOLE": (3, 0), "PINHOLE": (4, 0), "SIMPLE_RADIAL": (3, 1),
                 "RADIAL": (3, 2), "OPENCV": (4, 4), "FULL_OPENCV": (4, 8)}


def colmap_camera(model: str, values, what: str) -> tuple[np.ndarray, tuple[int, int]]:
    """``(K, (rows, cols))`` of a COLMAP camera: ``model`` and ``WIDTH HEIGHT PARAMS...``.

    COLMAP: "the upper left image corner has coordinate (0, 0) and the center of the upper
    left most pixel has coordinate (0.5, 0.5)" (doc/database.rst), so ``cx, cy`` convert by
    -0.5 (:func:`array_intrinsics`).
    """
    n_k, n_dist = COLMAP_MODELS[model]
    values = finite(values, what)
    if len(values) != 2 + n_k + n_dist:
        raise SacError(f"{what}: {model} takes {n_k + n_dist} parameters, got {len(values) - 2}")
    if np.any(values[2 + n_k:] != 0):
        raise SacError(f"{what}: lens distortion is not modelled; undistort the images first "
                       "(colmap image_undistorter) and use its PINHOLE model")
    size = image_size(values[0], values[1], what)
    k = values[2:2 + n_k]
    fx, fy, cx, cy = (k[0], k[0], k[1], k[2]) if n_k == 3 else tuple(k)
    names = ("f", "f", "cx", "cy") if n_k == 3 else ("fx", "fy", "cx", "cy")
    return array_intrinsics(fx, fy, cx, cy, size_rc=size, what=what, names=names), size

"""Synthetic aperture photography from posed photographs (camera arrays, drones).

``posed_calibration`` reads the poses (``engine.calib.poses``) and their images into a
``Calibration`` and the (V, rows, cols) frame stack, with the memory of the whole refocus
planned before the first image is decoded; ``refocus_stack`` samples every view once, from its
own image through the exact homography of each focal plane (``Calibration.at_depth``), and
combines the views there (``engine.recon.sap.sap_at_plane``): the same rectification the
confocal pipeline uses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from engine.calib.pose_core import check_principal_point, fov_intrinsics
from engine.calib.pose_formats import read_colmap_points
from engine.calib.poses import calibration_from_poses, read_poses, reference_plane
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.recon.sap import METHODS, sap_at_plane
from engine.storage.limits import MAX_LENGTH_MM, check_image_shape, check_memory
from engine.storage.images import read_image
from engine.storage.paths import inside

_IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp", ".pgm")
# The reference pixel, mm: from a micrometre (a microscope's array) to 100 m.
REF_PX_RANGE_MM = (1e-3, 1e5)
# Reference pixels warped and added per second, a quarter of what bench/bench_refocus_speed.py
# measures on a shared 2-core AMD EPYC (30 x 512^2 px per depth in ~100 ms: ~80 Mpx/s).
REFOCUS_PX_PER_S = 20e6
MAX_REFOCUS_S = 24 * 3600.0  # a refocus planned to run longer than a day is a typo


def _image_path(images_dir: Path, name: str, what: str) -> Path | None:
    """The image a pose names, inside ``images_dir`` (no absolute name, no ``..``, no link
    out), or the same stem with another image suffix (the AOS poses name ``.tiff`` files
    shipped as ``.png``)."""
    folder = f"--images {str(images_dir)!r}"
    direct = inside(images_dir, name, what=what, folder=folder)
    if direct.is_file():
        return direct
    for suffix in _IMAGE_SUFFIXES:
        other = direct.with_name(Path(name).stem + suffix)
        if other.is_file():
            return inside(images_dir, str(other.relative_to(images_dir)), what=what, folder=folder)
    return None


def _grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        return cv2.cvtColor(image, code)
    return image


def _read_view(path: Path, pose, first: np.ndarray | None) -> np.ndarray:
    # the guarded reader: the header's size checked against the limits before decoding
    image = _grey(read_image(path, what=f"view {pose.name}"))
    if image.dtype not in (np.uint8, np.uint16):
        raise SacError(f"view {path.name}: {image.dtype} images are not supported (8 or 16 bit)")
    check_image_shape(image.shape, name=f"view {path.name}")
    if first is not None and (image.shape != first.shape or image.dtype != first.dtype):
        raise SacError(f"view {path.name} is {image.shape[0]}x{image.shape[1]} {image.dtype}, "
                       f"the first view {first.shape[0]}x{first.shape[1]} {first.dtype}: every "
                       "view must have the same size")
    if pose.size_rc is not None and tuple(pose.size_rc) != image.shape:
        raise SacError(f"view {path.name} is {image.shape[0]}x{image.shape[1]}, its camera "
                       f"model says {pose.size_rc[0]}x{pose.size_rc[1]}")
    return image


def _points_depth(path: Path, poses) -> float | None:
    """Median depth of COLMAP's points (points3D.bin or .txt) along the mean viewing direction,
    from the mean centre; None without them."""
    xyz = read_colmap_points(path if path.is_dir() else path.parent)
    if xyz is None or not len(xyz):
        return None
    axis = np.mean([p.R[2] for p in poses], axis=0)
    axis /= np.linalg.norm(axis)
    centre = np.mean([p.center for p in poses], axis=0)
    return float(np.median((xyz - centre) @ axis))


def view_with_intrinsics(pose, size_rc, fov_deg, *, fmt: str):
    """The pose with intrinsics: ``--fov-deg`` first, else the file's own, else its field.

    AOS renders with ``glm::perspective(fovy, ...)``: its angle is the vertical field; the
    others' (``--fov-deg``, ``camera_angle_x``) the horizontal one.
    """
    axis = "rows" if fmt == "aos" else "cols"
    if fov_deg is not None:
        return pose.with_intrinsics(fov_intrinsics(size_rc, fov_deg, axis=axis), size_rc)
    if pose.K is not None:
        check_principal_point(pose.K, size_rc, f"view {pose.name}")
        return pose.with_intrinsics(pose.K, size_rc)
    if pose.fov_x_deg is not None:
        return pose.with_intrinsics(fov_intrinsics(size_rc, pose.fov_x_deg, what=f"view {pose.name} "
                                                   "camera_angle_x"), size_rc)
    if fmt == "aos":
        raise SacError("AOS poses carry no intrinsics: give --fov-deg (the AOS F0 sample code "
                       "uses 50.815436217896945)")
    raise SacError(f"view {pose.name}: the pose file gives no intrinsics (fl_x/fl_y/cx/cy or "
                   "camera_angle_x); give --fov-deg")


def refocus_bytes(view_count: int, image_shape_rc, itemsize: int, ref_shape_rc, *,
                  depth_count: int, method: str) -> int:
    """Bytes ``sac refocus`` holds at its peak: the frames as read and as float32, the
    (K, rows, cols) float32 stack and its previews, and one depth's working set (the mean is
    streamed view by view; the median and trimmed mean hold every view and its mask, twice
    while sorting)."""
    frame_px = int(np.prod(image_shape_rc))
    ref_px = int(np.prod(ref_shape_rc))
    frames = view_count * frame_px * (itemsize + 4)
    stack = depth_count * ref_px * 4 + ref_px * 8
    per_depth = ref_px * 24 if method == "mean" else view_count * ref_px * 10 + ref_px * 24
    return frames + stack + per_depth


def reference_point(fmt, poses, poses_path, plane_distance):
    """(point, normal) of the reference plane: ``--plane-distance`` along the mean viewing
    direction from the mean centre; else COLMAP's points (their median depth) or AOS's ground
    ``z = 0``."""
    axis = np.mean([p.R[2] for p in poses], axis=0)
    norm = float(np.linalg.norm(axis))
    if not norm > 1e-6:
        raise SacError("the views look in opposite directions: no mean viewing direction for "
                       "the reference plane")
    axis /= norm
    centre = np.mean([p.center for p in poses], axis=0)
    if plane_distance is None and fmt == "aos":
        return np.zeros(3), np.array([0.0, 0.0, 1.0]), "the AOS ground z = 0; --plane-distance places it"
    distance = plane_distance if plane_distance is not None else (
        _points_depth(poses_path, poses) if fmt == "colmap" else None)
    if distance is None:
        raise SacError(f"{'COLMAP model without points3D' if fmt == 'colmap' else 'transforms.json'}: "
                       "give --plane-distance (world units along the mean viewing direction)")
    if not distance > 0:
        raise SacError(f"the reference plane from COLMAP's points lies {distance:g} world units "
                       "behind the mean camera centre; give --plane-distance")
    return centre + distance * axis, axis, "--plane-distance"


def _check_plane_faces_views(poses, plane, what: str) -> None:
    """Refuse a reference plane behind every view (each looks away from it)."""
    facing = [float(p.R[2] @ -plane.normal) for p in poses]
    if max(facing) <= 0:
        raise SacError(f"the reference plane ({what}) lies behind every view: no camera looks "
                       "towards it")


def posed_calibration(poses_path, images_dir, *, fov_deg: float | None = None,
                      units_mm: float = 1000.0, plane_distance: float | None = None,
                      ref_px_mm: float | None = None, ref_shape_rc=None, depth_count: int = 1,
                      method: str = "mean", progress: Callable[[int, int], None] | None = None
                      ) -> tuple[Calibration, np.ndarray]:
    """The calibration of posed views and their frames.

    Parameters
    ----------
    poses_path : AOS JSON file, ``transforms.json``, or COLMAP model (folder, ``images.txt``
        or ``images.bin``).
    images_dir : folder holding the images the poses name (every name must stay inside it).
    fov_deg : field of view, for poses without intrinsics (AOS: vertical, as its renderer;
        otherwise horizontal).
    units_mm : millimetres per world unit (default: poses in metres).
    plane_distance : the reference plane's distance along the mean viewing direction from the
        mean camera centre (world units); default the median depth of COLMAP's points, the
        ground z = 0 for AOS; required for transforms.json.
    ref_px_mm, ref_shape_rc : the reference grid (default: median ground resolution, the
        images' size).
    depth_count, method : what the refocus will do with them, for the memory plan.

    Returns
    -------
    (Calibration, frames (V, rows, cols) uint8 or uint16).
    """
    if method not in METHODS:
        raise SacError(f"method {method!r} must be one of {METHODS}")
    if not (isinstance(units_mm, (int, float)) and 1e-6 <= units_mm <= 1e9):
        raise SacError(f"--units-mm {units_mm!r} must lie within 1e-06..1e+09 mm per world unit")
    poses_path, images_dir = Path(poses_path), Path(images_dir)
    poses, fmt = read_poses(poses_path)
    if not images_dir.is_dir():
        raise SacError(f"--images {images_dir}: not a folder")
    paths = [_image_path(images_dir, p.name, f"pose file {poses_path.name}, view {p.name[:80]!r}")
             for p in poses]
    missing = [p.name for p, path in zip(poses, paths) if path is None]
    if missing:
        raise SacError(f"{len(missing)} of the {len(poses)} posed views have no image in "
                       f"{images_dir} (first: {missing[0][:80]})")
    first = _read_view(paths[0], poses[0], None)
    size_rc = first.shape
    poses = [view_with_intrinsics(p, size_rc, fov_deg, fmt=fmt) for p in poses]
    point, normal, plane_what = reference_point(fmt, poses, poses_path, plane_distance)
    if ref_px_mm is not None:
        ref_px = ref_px_mm / units_mm
    if ref_shape_rc is not None:
        check_image_shape(ref_shape_rc, name="--ref-shape")
    try:
        plane = reference_plane(poses, point=point, normal=normal,
                                ref_px=None if ref_px_mm is None else ref_px, ref_shape_rc=ref_shape_rc)
    except SacError as exc:
        raise SacError(f"{exc} (reference plane: {plane_what})") from None
    _check_plane_faces_views(poses, plane, plane_what)
    grid_mm = plane.px * units_mm
    lo, hi = REF_PX_RANGE_MM
    if not lo <= grid_mm <= hi:
        raise SacError(f"the reference pixel would be {grid_mm:.3g} mm (from the poses' ground "
                       f"resolution x --units-mm {units_mm:g}); expected {lo:g}..{hi:g} mm: check "
                       "--units-mm, --ref-px-mm or the focal lengths")
    heights_mm = np.array([(p.center - plane.origin) @ plane.normal for p in poses]) * units_mm
    if not np.all(heights_mm <= MAX_LENGTH_MM * 1e3):
        raise SacError(f"a view lies {heights_mm.max() / 1e3:.3g} m from the reference plane; "
                       "check the poses' translations and --units-mm")
    need = refocus_bytes(len(poses), size_rc, first.itemsize, plane.shape_rc,
                         depth_count=depth_count, method=method)
    check_memory(need, what=f"refocusing {len(poses)} views of {size_rc[0]}x{size_rc[1]} px onto "
                            f"a {plane.shape_rc[0]}x{plane.shape_rc[1]} grid at {depth_count} "
                            f"depth(s) ({method})")
    seconds = len(poses) * depth_count * plane.shape_rc[0] * plane.shape_rc[1] / REFOCUS_PX_PER_S
    if seconds > MAX_REFOCUS_S:
        raise SacError(f"refocusing {len(poses)} views at {depth_count} depths onto a "
                       f"{plane.shape_rc[0]}x{plane.shape_rc[1]} grid would take about "
                       f"{seconds / 3600:.0f} h; use fewer --depths or views, or a smaller --ref-shape")
    frames = np.empty((len(poses), *size_rc), first.dtype)
    frames[0] = first
    if progress is not None:
        progress(1, len(poses))
    for k in range(1, len(poses)):
        frames[k] = _read_view(paths[k], poses[k], first)
        if progress is not None:
            progress(k + 1, len(poses))
    calibration = calibration_from_poses(poses, plane, units_mm=units_mm, dtype=str(first.dtype),
                                         name=f"{fmt}:{poses_path.stem}")
    return calibration, frames


def refocus_stack(frames: np.ndarray, calibration: Calibration, depths_mm, *,
                  focal_plane: FocalPlane = FocalPlane(), method: str = "mean",
                  progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """(K, rows, cols) float32 SAP images of ``focal_plane`` (its tilt) at each of ``depths_mm``
    (:func:`sap_at_plane`), NaN where no view sees the plane; a plane no view sees at all is
    refused (an empty page is no answer).

    The frames are converted to float32 once for every depth (a uint8 warp would round).
    """
    depths = np.asarray(depths_mm, float).ravel()
    samples = np.asarray(frames).astype(np.float32)
    pages = np.empty((len(depths), *calibration.ref_shape_rc), np.float32)
    for j, depth in enumerate(depths):
        sap = sap_at_plane(samples, calibration, focal_plane.at_depth(float(depth)), method=method)
        if not sap.valid.any():
            raise SacError(f"--depths {depth:g} mm: no view sees the focal plane inside the "
                           "reference grid")
        np.copyto(pages[j], np.where(sap.valid, sap.image, np.float32(np.nan)))
        if progress is not None:
            progress(j + 1, len(depths))
    return pages


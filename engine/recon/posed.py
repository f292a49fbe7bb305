"""Synthetic aperture photography from posed photographs (camera arrays, drones).

``posed_calibration`` reads the poses (``engine.calib.poses``) and their images into a
``Calibration`` and the (V, rows, cols) frame stack; ``refocus_stack`` samples every view once,
from its own image through the exact homography of each focal plane (``Calibration.at_depth``),
and combines the views there: the same rectification the confocal pipeline uses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from engine.calib.pose_formats import read_colmap_points
from engine.calib.poses import (calibration_from_poses, intrinsics_from_fov, read_poses,
                                reference_plane)
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.imageio import read_image
from engine.recon.sap import sap_at_plane

_IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg", ".bmp", ".pgm")


def _image_path(images_dir: Path, name: str) -> Path | None:
    """The image a pose names, or the same stem with another image suffix (the AOS poses
    name ``.tiff`` files shipped as ``.png``)."""
    direct = images_dir / name
    if direct.is_file():
        return direct
    stem = Path(name).stem
    for suffix in _IMAGE_SUFFIXES:
        other = images_dir / (stem + suffix)
        if other.is_file():
            return other
    return None


def _grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        return cv2.cvtColor(image, code)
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


def _with_intrinsics(pose, size_rc, fov_deg):
    """The pose with intrinsics: ``--fov-deg`` first, else the file's own, else its field."""
    if fov_deg is not None:
        return pose.with_intrinsics(intrinsics_from_fov(size_rc, fov_deg), size_rc)
    if pose.K is not None:
        return pose
    if pose.fov_x_deg is not None:
        return pose.with_intrinsics(intrinsics_from_fov(size_rc, pose.fov_x_deg), size_rc)
    raise SacError(f"view {pose.name}: the pose file gives no intrinsics (fl_x/fl_y/cx/cy or "
                   "camera_angle_x); give --fov-deg")


def posed_calibration(poses_path, images_dir, *, fov_deg: float | None = None,
                      units_mm: float = 1000.0, plane_distance: float | None = None,
                      ref_px_mm: float | None = None, ref_shape_rc=None,
                      progress: Callable[[int, int], None] | None = None
                      ) -> tuple[Calibration, np.ndarray]:
    """The calibration of posed views and their frames.

    Parameters
    ----------
    poses_path : AOS JSON file, ``transforms.json``, or COLMAP model (folder, ``images.txt``
        or ``images.bin``).
    images_dir : folder holding the images the poses name.
    fov_deg : horizontal field of view, for poses without intrinsics (AOS); required there.
    units_mm : millimetres per world unit (default: poses in metres).
    plane_distance : COLMAP: the reference plane's distance along the mean viewing direction
        (world units); default the median depth of ``points3D.txt``. AOS: the plane is z = 0.
    ref_px_mm, ref_shape_rc : the reference grid (default: median ground resolution, the
        images' size).

    Returns
    -------
    (Calibration, frames (V, rows, cols) uint8 or uint16).
    """
    poses_path, images_dir = Path(poses_path), Path(images_dir)
    poses, fmt = read_poses(poses_path)
    if not images_dir.is_dir():
        raise SacError(f"--images {images_dir}: not a folder")
    paths = [_image_path(images_dir, p.name) for p in poses]
    missing = [p.name for p, path in zip(poses, paths) if path is None]
    if missing:
        raise SacError(f"{len(missing)} of the {len(poses)} posed views have no image in "
                       f"{images_dir} (first: {missing[0]})")
    frames = []
    for k, (pose, path) in enumerate(zip(poses, paths)):
        image = _grey(read_image(path, what=f"view {pose.name}"))
        if image.dtype not in (np.uint8, np.uint16):
            raise SacError(f"view {path.name}: {image.dtype} images are not supported (8 or 16 bit)")
        if frames and (image.shape != frames[0].shape or image.dtype != frames[0].dtype):
            raise SacError(f"view {path.name} is {image.shape[0]}x{image.shape[1]} {image.dtype}, "
                           f"the first view {frames[0].shape[0]}x{frames[0].shape[1]} "
                           f"{frames[0].dtype}: every view must have the same size")
        if pose.size_rc is not None and tuple(pose.size_rc) != image.shape:
            raise SacError(f"view {path.name} is {image.shape[0]}x{image.shape[1]}, its camera "
                           f"model says {pose.size_rc[0]}x{pose.size_rc[1]}")
        frames.append(image)
        if progress is not None:
            progress(k + 1, len(poses))
    size_rc = frames[0].shape
    if fmt == "aos":
        if fov_deg is None:
            raise SacError("AOS poses carry no intrinsics: give --fov-deg (the AOS F0 sample "
                           "code uses 50.815436217896945)")
        K = intrinsics_from_fov(size_rc, fov_deg)
        poses = [p.with_intrinsics(K, size_rc) for p in poses]
        point, normal = np.zeros(3), np.array([0.0, 0.0, 1.0])
    else:
        poses = [_with_intrinsics(p, size_rc, fov_deg) for p in poses]
        distance = plane_distance if plane_distance is not None else (
            _points_depth(poses_path, poses) if fmt == "colmap" else None)
        if distance is None or not distance > 0:
            raise SacError(f"{'COLMAP model without points3D' if fmt == 'colmap' else 'transforms.json'}: "
                           "give --plane-distance (world units along the mean viewing direction)")
        axis = np.mean([p.R[2] for p in poses], axis=0)
        axis /= np.linalg.norm(axis)
        point, normal = np.mean([p.center for p in poses], axis=0) + distance * axis, axis
    ref_px = None if ref_px_mm is None else ref_px_mm / units_mm
    plane = reference_plane(poses, point=point, normal=normal, ref_px=ref_px, ref_shape_rc=ref_shape_rc)
    calibration = calibration_from_poses(poses, plane, units_mm=units_mm, dtype=str(frames[0].dtype),
                                         name=f"{fmt}:{poses_path.stem}")
    return calibration, np.stack(frames)


def refocus_stack(frames: np.ndarray, calibration: Calibration, depths_mm, *,
                  tilt_rows_deg: float = 0.0, tilt_cols_deg: float = 0.0, method: str = "mean",
                  progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """(K, rows, cols) float32 SAP images at ``depths_mm`` (:func:`sap_at_plane`), NaN where no
    view sees the plane."""
    depths = np.asarray(depths_mm, float).ravel()
    pages = []
    for j, depth in enumerate(depths):
        sap = sap_at_plane(frames, calibration, float(depth), tilt_rows_deg=tilt_rows_deg,
                           tilt_cols_deg=tilt_cols_deg, method=method)
        pages.append(np.where(sap.valid, sap.image, np.nan).astype(np.float32))
        if progress is not None:
            progress(j + 1, len(depths))
    return np.stack(pages)

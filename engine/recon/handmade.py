"""Hand-made calibrations of a mirror-array rig, for tests, benchmarks and demos of reconstruction.

A grid of virtual cameras tiles one physical camera frame and a grid of virtual projectors one
projector frame, each registered to the reference plane by a mild, known homography (some
mirrored). No simulator is involved: the geometry is simply stated, which is what tests of
rectification and refocusing need as ground truth.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.geometry.homography import normalized, translation


def mild_homography(rng: np.random.Generator, *, src_shape_rc, dst_shape_rc, margin: float = 0.04,
                    mirrored: bool = False) -> np.ndarray:
    """A homography dst_from_src mapping the src grid well inside a dst region.

    The src corners land at the dst corners inset by ``margin`` (a fraction of the size) and
    jittered by up to ``margin`` / 2, so the map is a mild perspective; ``mirrored`` flips
    columns (negative orientation, as a device seen in a mirror).
    """
    s_rows, s_cols = src_shape_rc
    d_rows, d_cols = dst_shape_rc
    src = np.array([[0, 0], [s_cols - 1, 0], [s_cols - 1, s_rows - 1], [0, s_rows - 1]], np.float32)
    inset = np.array([[margin, margin], [1 - margin, margin], [1 - margin, 1 - margin],
                      [margin, 1 - margin]])
    inset += rng.uniform(-1, 1, inset.shape) * abs(margin) / 2
    if mirrored:
        inset = inset[[1, 0, 3, 2]]
    dst = (inset * [d_cols - 1, d_rows - 1]).astype(np.float32)
    return normalized(cv2.getPerspectiveTransform(src, dst))


def grid_calibration(*, grid_rc=(4, 4), camera_region_rc=(512, 768), projector_region_rc=(192, 256),
                     ref_shape_rc=(512, 512), ref_px_mm: float = 0.5,
                     focal_distance_mm: float = 1000.0, aperture_pitch_px: float = 120.0,
                     coaxial: bool = False, mirrored_every: int = 3, margin: float = 0.04, seed: int = 0,
                     camera_dtype: str = "uint16") -> Calibration:
    """A rig of ``grid_rc`` virtual cameras and projectors tiling one camera and one projector.

    Parameters
    ----------
    grid_rc : (rows, cols) of the mirror grid; V = M = rows * cols.
    camera_region_rc, projector_region_rc : (rows, cols) of each virtual device's region.
    aperture_pitch_px : spacing of the devices on the aperture plane, in reference pixels.
    coaxial : if True, camera k shares its centre (aperture position) with projector k.
    mirrored_every : every n-th device is mirrored (det < 0); 0 for none.
    margin : inset of the reference grid's corners in each region (negative: the grid
        overflows the region, so part of the reference plane is unseen).
    """
    rng = np.random.default_rng(seed)
    g_rows, g_cols = grid_rc

    def devices(prefix, region_shape, coax):
        out = []
        for index in range(g_rows * g_cols):
            gr, gc = divmod(index, g_cols)
            row0, col0 = gr * region_shape[0], gc * region_shape[1]
            mirrored = bool(mirrored_every) and index % mirrored_every == mirrored_every - 1
            local = mild_homography(rng, src_shape_rc=ref_shape_rc, dst_shape_rc=region_shape,
                                    margin=margin, mirrored=mirrored)
            aperture = aperture_pitch_px * np.array([gc - (g_cols - 1) / 2, gr - (g_rows - 1) / 2])
            out.append(VirtualDevice(f"{prefix}{index}", 0, (row0, col0, *region_shape),
                                     translation(col0, row0) @ local, aperture,
                                     index if coax else None))
        return tuple(out)

    cams = devices("cam", camera_region_rc, coaxial)
    projs = devices("proj", projector_region_rc, False)
    cam_fmt = FrameFormat(1, (g_rows * camera_region_rc[0], g_cols * camera_region_rc[1]),
                          camera_dtype)
    proj_fmt = FrameFormat(1, (g_rows * projector_region_rc[0], g_cols * projector_region_rc[1]),
                           "uint8")
    return Calibration(rig_name="handmade-grid", ref_shape_rc=tuple(ref_shape_rc),
                       ref_px_mm=ref_px_mm, focal_distance_mm=focal_distance_mm,
                       projectors=projs, cameras=cams, projector_format=proj_fmt,
                       camera_format=cam_fmt, source="measured")


def frames_from_views(views: np.ndarray, calibration: Calibration, *, fill: float = 0.0
                      ) -> np.ndarray:
    """The physical camera frames in which each camera sees its reference image.

    The inverse of rectification, for tests: view k (reference coordinates) is warped into
    camera k's region of its physical frame (bilinear). ``views`` is (V, ref_rows, ref_cols)
    in grey levels; returns the camera format's frame array (count, rows, cols), values rounded
    and clipped to its dtype, ``fill`` outside the regions.
    """
    fmt = calibration.camera_format
    frames = np.full(fmt.array_shape, fill, np.float32)
    for k, cam in enumerate(calibration.cameras):
        row0, col0, rows, cols = cam.region_rc
        frames[cam.physical_index, row0:row0 + rows, col0:col0 + cols] = cv2.warpPerspective(
            np.asarray(views[k], np.float32), cam.region_from_ref(), (cols, rows),
            flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    info = np.iinfo(fmt.dtype)
    return np.clip(np.rint(frames), info.min, info.max).astype(fmt.dtype)

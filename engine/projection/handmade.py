"""Hand-made calibrations: a grid of virtual projectors with chosen homographies.

For tests, benchmarks and demos before a rig is calibrated: each virtual projector owns one
cell of a ``grid_rc`` layout of its physical frame and sees the reference grid through a
homography that fits the reference grid into the cell, optionally mirrored, perturbed by a
mild random perspective. Cameras mirror the projectors (same regions and homographies).
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.calib.structure import Calibration, FrameFormat, VirtualDevice
from engine.geometry.homography import normalized, translation


def fit_homography(ref_shape_rc, region_rc, *, mirrored: bool = False, jitter: float = 0.0,
                   rng: np.random.Generator | None = None) -> np.ndarray:
    """(3, 3) region-local pixels <- reference pixels: the reference grid scaled into the
    middle 80% of a region of ``region_rc[2:]``, flipped left-right when ``mirrored``
    (det < 0), with each corner moved by up to ``jitter`` of the region size."""
    rows, cols = region_rc[2:]
    ref_rows, ref_cols = ref_shape_rc
    corners = np.array([[0, 0], [ref_cols - 1, 0], [ref_cols - 1, ref_rows - 1], [0, ref_rows - 1]],
                       np.float64)
    u = np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]])
    if mirrored:
        u[:, 0] = 1.0 - u[:, 0]
    if jitter and rng is not None:
        u = u + rng.uniform(-jitter, jitter, size=u.shape)
    target = u * np.array([cols - 1, rows - 1])
    return normalized(cv2.getPerspectiveTransform(corners.astype(np.float32),
                                                  target.astype(np.float32)))


def grid_calibration(*, ref_shape_rc=(256, 256), frame_rc=(768, 1024), grid_rc=(4, 4),
                     count: int = 1, dtype: str = "uint8", mirrored=(), jitter: float = 0.0,
                     seed: int = 0, aperture_pitch_px: float = 400.0,
                     focal_distance_mm: float = 1000.0, ref_px_mm: float = 0.5) -> Calibration:
    """A calibration of ``count`` physical projectors each split into ``grid_rc`` regions.

    Parameters
    ----------
    ref_shape_rc : reference grid (rows, cols).
    frame_rc : physical frame (rows, cols); regions are its ``grid_rc`` cells.
    count : physical projectors (1 for a mirror array).
    mirrored : indices of virtual projectors seen in a mirror (homography with det < 0).
    jitter : corner perturbation as a fraction of the region (mild perspective).
    aperture_pitch_px : spacing of the devices' aperture positions, in reference pixels, laid
        out on the same grid as the regions (for plane + parallax refocusing).
    """
    rng = np.random.default_rng(seed)
    gr, gc = grid_rc
    cell_r, cell_c = frame_rc[0] // gr, frame_rc[1] // gc
    devices = []
    for p in range(count):
        for i in range(gr):
            for j in range(gc):
                k = len(devices)
                region = (i * cell_r, j * cell_c, cell_r, cell_c)
                local = fit_homography(ref_shape_rc, region, mirrored=k in mirrored,
                                       jitter=jitter, rng=rng)
                aperture = aperture_pitch_px * np.array([j - (gc - 1) / 2.0, i - (gr - 1) / 2.0])
                devices.append(VirtualDevice(f"p{p}m{i}{j}", p, region,
                                             translation(region[1], region[0]) @ local,
                                             aperture + 0.1 * aperture_pitch_px * p))
    fmt = FrameFormat(count, tuple(frame_rc), dtype)
    return Calibration(rig_name="handmade-grid", ref_shape_rc=tuple(ref_shape_rc),
                       ref_px_mm=ref_px_mm, focal_distance_mm=focal_distance_mm,
                       projectors=tuple(devices), cameras=tuple(devices),
                       projector_format=fmt, camera_format=fmt, source="measured")

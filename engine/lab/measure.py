"""Measurements in a result image: cursor readout, ROI statistics, line profiles, scale bars.

Positions are (row, col) pixel indices of the image; on reference-plane images one pixel is
``ref_px_mm`` on the focal plane (``Calibration.ref_px_mm``) and (0, 0) is the grid's corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.colour_bar import scale_bar_mm  # noqa: F401 (the lab's figures use it)
from engine.errors import SacError


def readout(image: np.ndarray, row: float, col: float, *, px_mm: float | None = None,
            step: int = 1) -> str | None:
    """``"row 12, col 40 (2.40, 8.00 mm): 0.213"`` under the cursor, None outside the image.

    row, col : the cursor in original pixels; ``image`` holds every ``step``-th of them, and
    the pixel read out (and named) is the sampled one the cursor is over.
    """
    r, c = int(np.floor(row / step)), int(np.floor(col / step))
    if not (0 <= r < image.shape[0] and 0 <= c < image.shape[1]):
        return None
    value = image[r, c]
    r, c = r * step, c * step
    if np.ndim(value):
        text = ", ".join(f"{v:.4g}" for v in np.ravel(value))
    else:
        text = "NaN" if not np.isfinite(value) else f"{value:.4g}"
    where = "" if px_mm is None else f" ({r * px_mm:.2f}, {c * px_mm:.2f} mm)"
    return f"row {r}, col {c}{where}: {text}"


@dataclass(frozen=True)
class RoiStats:
    """Statistics of the finite pixels inside a rectangle.

    rows, cols : (start, stop) pixel index ranges (stop exclusive), clipped to the image.
    count : finite pixels inside.
    mean, std : their mean and (population) standard deviation.
    contrast : std / mean, the RMS contrast (NaN when the mean is 0).
    """

    rows: tuple[int, int]
    cols: tuple[int, int]
    count: int
    mean: float
    std: float
    contrast: float

    def text(self, *, px_mm: float | None = None) -> str:
        size = (f"{self.rows[1] - self.rows[0]}x{self.cols[1] - self.cols[0]} px")
        if px_mm is not None:
            size += (f" ({(self.rows[1] - self.rows[0]) * px_mm:.2f} x "
                     f"{(self.cols[1] - self.cols[0]) * px_mm:.2f} mm)")
        return (f"ROI {size}: mean {self.mean:.4g}, std {self.std:.4g}, "
                f"contrast {self.contrast:.3f} ({self.count} px)")


def roi_stats(image: np.ndarray, rows: tuple[int, int], cols: tuple[int, int]) -> RoiStats:
    """Mean, std and RMS contrast of ``image[r0:r1, c0:c1]`` (NaN pixels left out)."""
    image = np.asarray(image)
    r0, r1 = (int(np.clip(v, 0, image.shape[0])) for v in rows)
    c0, c1 = (int(np.clip(v, 0, image.shape[1])) for v in cols)
    patch = image[r0:r1, c0:c1].astype(np.float64)
    values = patch[np.isfinite(patch)]
    if values.size == 0:
        raise SacError("the ROI holds no valid pixel: move it onto the image")
    mean, std = float(values.mean()), float(values.std())
    return RoiStats((r0, r1), (c0, c1), int(values.size), mean, std,
                    std / mean if mean else float("nan"))


def line_profile(image: np.ndarray, start_rc, end_rc, *, samples: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Values along the segment ``start_rc`` -> ``end_rc`` (bilinear, NaN outside).

    Returns (distance_px (n,), values (n,) float64), one sample per pixel of length unless
    ``samples`` is given.
    """
    image = np.asarray(image, np.float64)
    (r0, c0), (r1, c1) = (np.asarray(p, np.float64) for p in (start_rc, end_rc))
    length = float(np.hypot(r1 - r0, c1 - c0))
    n = int(samples) if samples else max(2, int(np.ceil(length)) + 1)
    t = np.linspace(0.0, 1.0, n)
    r, c = r0 + t * (r1 - r0), c0 + t * (c1 - c0)
    rows, cols = image.shape
    ri, ci = np.floor(r).astype(int), np.floor(c).astype(int)
    inside = (ri >= 0) & (ci >= 0) & (ri < rows - 1) & (ci < cols - 1)
    # Points on the last row/col edge are sampled from the last full cell.
    ri, ci = np.clip(ri, 0, max(rows - 2, 0)), np.clip(ci, 0, max(cols - 2, 0))
    fr, fc = r - ri, c - ci
    if rows < 2 or cols < 2:
        return t * length, np.full(n, np.nan)
    values = (image[ri, ci] * (1 - fr) * (1 - fc) + image[ri + 1, ci] * fr * (1 - fc)
              + image[ri, ci + 1] * (1 - fr) * fc + image[ri + 1, ci + 1] * fr * fc)
    edge = (r >= 0) & (c >= 0) & (r <= rows - 1) & (c <= cols - 1)
    values = np.where(inside | edge, values, np.nan)
    return t * length, values


def profile_in_units(distance_px: np.ndarray, values: np.ndarray, *,
                     px_mm: float | None = None) -> tuple[np.ndarray, str, str]:
    """A line profile (``line_profile``'s) as the Results tab shows it: the distances in mm on
    the reference plane (``px_mm`` per pixel; px where None), the unit, and the summary line
    ``"line 12.40 mm, mean 0.213"`` (NaN samples left out of the mean)."""
    unit, scale = ("px", 1.0) if px_mm is None else ("mm", float(px_mm))
    distance = np.asarray(distance_px, np.float64) * scale
    return distance, unit, f"line {distance[-1]:.2f} {unit}, mean {np.nanmean(values):.4g}"

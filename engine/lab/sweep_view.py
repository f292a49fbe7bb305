"""A finished focal sweep as the lab browses it: cross-sections by depth and the depth map."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.sweep.reconstruct import read_sweep_json
from engine.sweep.stack import read_stack
from engine.tiffio import read_tiff


@dataclass(frozen=True)
class SweepView:
    """depths_mm : (K,) the swept focal planes.
    stack : (K, rows, cols) float32, confocal cross-section over floodlit per depth.
    depth_map_mm : (rows, cols) float32, depth of peak response, NaN where none responds.
    confidence : (rows, cols) float32.
    """

    folder: Path
    depths_mm: np.ndarray
    stack: np.ndarray
    depth_map_mm: np.ndarray
    confidence: np.ndarray

    def nearest(self, depth_mm: float) -> int:
        """Index of the cross-section nearest ``depth_mm``."""
        return int(np.argmin(np.abs(self.depths_mm - float(depth_mm))))


def open_sweep(folder) -> SweepView:
    """Read a sweep folder written by ``sac sweep`` (``SacError`` if anything is missing or
    does not fit together)."""
    folder = Path(folder)
    report = read_sweep_json(folder)
    outputs = report.get("outputs", {})
    try:
        depths = np.asarray(report["depths_mm"], np.float64)
        stack = read_stack(folder / outputs["stack"])
        depth_map = read_tiff(folder / outputs["depth_map"], what="depth map")
        confidence = read_tiff(folder / outputs["confidence"], what="confidence map")
    except (KeyError, TypeError, ValueError) as exc:
        raise SacError(f"{folder / 'sweep.json'}: missing or malformed entry {exc}") from None
    if stack.shape[0] != depths.size or depth_map.shape != stack.shape[1:] \
            or confidence.shape != stack.shape[1:]:
        raise SacError(f"{folder}: stack {stack.shape}, depth map {depth_map.shape} and "
                       f"{depths.size} depths do not fit together")
    return SweepView(folder, depths, stack.astype(np.float32), depth_map.astype(np.float32),
                     confidence.astype(np.float32))

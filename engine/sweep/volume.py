"""The sweep as one OME-Zarr store (``sweep.ome.zarr``): the cross-sections (C / F of the
central camera) as the root image with ``z, y, x`` axes in mm, and the confocal + SAP stack,
the depth map and the confidence as child images on the same reference grid. Written by
``sac sweep`` and, depth by depth from workers, by ``sac reprocess``."""

from __future__ import annotations

import numpy as np

from engine.omezarr.write import Grid, VolumeWriter
from engine.sweep.depth_map import DepthMap

STORE_NAME = "sweep.ome.zarr"
# image name -> (label, what a pixel holds); "" is the root image.
STACKS = {"": ("cross-sections", "C / F of the central camera (NaN: nothing lit)"),
          "sap": ("confocal + SAP over SAP", "confocal + SAP / SAP (NaN: nothing lit)")}
MAPS = {"depth-map": ("depth map", "depth mm in front of the reference plane (NaN: no depth)"),
        "confidence": ("confidence", "confidence, units of the on-plane response")}


def sweep_writer(path, depths_mm: np.ndarray, *, px_mm: float, shape_rc, attrs: dict) -> VolumeWriter:
    """A ``VolumeWriter`` at ``path`` with the sweep's four images made (all NaN until written).

    Parameters
    ----------
    depths_mm : (K,) evenly spaced focal depths (the z axis).
    px_mm : reference pixel size; shape_rc : (rows, cols) of the reference grid.
    attrs : recorded under the store's ``sac`` attributes (``depths_mm`` is added).
    """
    depths = tuple(float(d) for d in np.asarray(depths_mm, float))
    writer = VolumeWriter(path, kind="sweep", attrs={**attrs, "depths_mm": list(depths)})
    try:
        for name, (label, values) in STACKS.items():
            writer.create(name, Grid(px_mm, tuple(shape_rc), depths), label=label, values=values)
        for name, (label, values) in MAPS.items():
            writer.create(name, Grid(px_mm, tuple(shape_rc)), label=label, values=values)
    except BaseException:
        writer.abort()
        raise
    return writer


def write_depth_images(writer: VolumeWriter, depth_map: DepthMap) -> None:
    """The depth map and confidence into a ``sweep_writer``'s store."""
    writer.write("depth-map", depth_map.depth_mm)
    writer.write("confidence", depth_map.confidence)

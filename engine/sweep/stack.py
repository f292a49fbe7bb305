"""Cross-sections of one depth, and the multi-page float32 TIFF stack of a sweep."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.pipeline.products import Products, filled, single_view
from engine.recon.estimate import Estimate
from engine.tiffio import read_tiff, write_tiff

# Pixels whose floodlit view is below this fraction of its 99th percentile see nothing lit
# (the light trap, shadows): their ratio would be noise over noise.
DARK_FRACTION = 0.05


def over_floodlit(confocal: Estimate, floodlit: Estimate, *, dark_fraction: float = DARK_FRACTION
                  ) -> np.ndarray:
    """C / F of one view: the albedo- and irradiance-free confocal response.

    Parameters
    ----------
    confocal, floodlit : (rows, cols) estimates of one view (or of the combined views).

    Returns
    -------
    (rows, cols) float32; never-extracted pixels (tile margins) filled from their neighbours
    first, NaN where the floodlit view is invalid or dark.
    """
    flood = np.where(floodlit.valid, floodlit.image, 0.0).astype(np.float32)
    lit = flood[floodlit.valid]
    if lit.size == 0:
        return np.full(flood.shape, np.nan, np.float32)
    bright = floodlit.valid & (flood > dark_fraction * float(np.percentile(lit, 99)))
    signal = filled(confocal)
    # Filled margins are only as good as their neighbours: a pixel with none stays out.
    near = confocal.valid | (signal != 0)
    keep = bright & near
    out = np.full(flood.shape, np.nan, np.float32)
    out[keep] = signal[keep] / flood[keep]
    return out


def cross_sections(products: Products, *, camera: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(confocal / floodlit of ``camera`` (default: the central one), confocal + SAP over SAP),
    each (rows, cols) float32 with NaN where nothing is lit."""
    camera = products.camera if camera is None else camera
    single = over_floodlit(single_view(products.confocal[products.estimator], camera),
                           single_view(products.floodlit, camera))
    combined = over_floodlit(products.confocal_sap, products.sap)
    return single, combined


def write_stack(path, pages: np.ndarray, *, ref_px_mm: float | None = None,
                depths_mm: np.ndarray | None = None) -> Path:
    """Write (K, rows, cols) float32 pages as a K-slice ImageJ TIFF (axes ZYX).

    ``ref_px_mm`` (pixel size on the reference plane) and ``depths_mm`` (K evenly spaced focal
    depths: z-spacing and the first slice's depth) go into its metadata, so Fiji and napari
    open the stack at physical scale (docs/sweep.md).
    """
    pages = np.asarray(pages)
    if pages.ndim != 3 or pages.shape[0] < 1:
        raise SacError(f"a stack needs (pages, rows, cols) images, got shape {pages.shape}")
    z = {}
    if depths_mm is not None:
        depths_mm = np.asarray(depths_mm, float)
        if depths_mm.shape != (pages.shape[0],):
            raise SacError(f"{pages.shape[0]} stack pages need as many depths, got {depths_mm.size}")
        step = float(depths_mm[1] - depths_mm[0]) if depths_mm.size > 1 else 0.0
        z = {"z_spacing_mm": step or None, "z_origin_mm": float(depths_mm[0]) if step else None}
    return write_tiff(path, pages.astype(np.float32, copy=False), axes="ZYX", pixel_mm=ref_px_mm,
                      what="TIFF stack", **z)


def read_stack(path) -> np.ndarray:
    """(K, rows, cols) float32 pages of a stack written by ``write_stack``."""
    pages = read_tiff(path, what="TIFF stack")
    return pages[None] if pages.ndim == 2 else pages

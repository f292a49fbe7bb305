"""The result images the lab shows and exports, by name, from a ``Products``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine import colour_bar

from engine.errors import SacError
from engine.lab.export import export_image
from engine.lab.levels import auto_levels
from engine.pipeline.products import ESTIMATORS, Products, filled, single_view  # noqa: F401


def result_images(products: Products, *, refocused_sap=None) -> dict[str, np.ndarray]:
    """``{name: (rows, cols) float32}``: every result, invalid pixels NaN.

    Single-view images (floodlit, per-estimator confocal, direct, global) are those of the
    reference camera ``products.camera``; ``refocused_sap`` (an ``Estimate``, the depth
    slider's SAP) is added as "SAP refocused" when given.
    """
    cam = products.camera

    def shown(estimate) -> np.ndarray:
        # Never-extracted tile margins are filled from their neighbours so the tile grid does
        # not print into the image; valid pixels keep their raw values, the rest stays NaN.
        image = filled(estimate)
        reached = estimate.valid | (image != 0)
        return np.where(reached, image, np.nan).astype(np.float32)

    images = {"floodlit": shown(single_view(products.floodlit, cam)), "SAP": shown(products.sap)}
    if refocused_sap is not None:
        images["SAP refocused"] = shown(refocused_sap)
    for name, estimate in products.confocal.items():
        images[f"confocal {name}"] = shown(single_view(estimate, cam))
    images[f"confocal + SAP ({products.estimator})"] = shown(products.confocal_sap)
    images["direct"] = shown(single_view(products.direct, cam))
    images["global"] = shown(single_view(products.global_, cam))
    return images


def file_stem(name: str) -> str:
    """A result name as a file name: ``"confocal + SAP (normalized)"`` -> ``confocal_SAP_normalized``."""
    cleaned = "".join(ch if ch.isalnum() else "_" for ch in name)
    return "_".join(part for part in cleaned.split("_") if part)


def export_results(images: dict[str, np.ndarray], folder, *, suffix: str = ".tiff",
                   ref_px_mm: float | None = None) -> list[Path]:
    """Write every image to ``folder/<stem><suffix>`` (TIFF keeps values and the pixel size
    ``ref_px_mm``, PNG for display)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SacError(f"export folder {str(folder)!r} does not exist")
    if not images:
        raise SacError("nothing to export yet: run an acquisition or open a session")
    return [export_image(folder / f"{file_stem(name)}{suffix}", image, ref_px_mm=ref_px_mm)
            for name, image in images.items()]


def contact_sheet(images: dict[str, np.ndarray], *, columns: int | None = None,
                  tile_px: int = 320, levels: dict | None = None,
                  ref_px_mm: float | None = None) -> np.ndarray:
    """Every image side by side with its name and the levels it is shown with: (rows, cols)
    uint8 (``engine.colour_bar.contact_sheet``; a scale bar with ``ref_px_mm``).

    Each image is shown from its ``levels[name]`` ``(lo, hi)`` (default: ``auto_levels``);
    NaN is black. ``columns`` defaults to ceil(sqrt(n)).
    """
    if not images:
        raise SacError("nothing to put on a contact sheet yet: run an acquisition or open a session")
    panels = []
    for name, image in images.items():
        image = np.asarray(image, np.float32)
        lo, hi = (levels or {}).get(name) or auto_levels(image)
        scaled = np.clip((np.nan_to_num(image, nan=lo) - lo) / (hi - lo), 0, 1) * 255
        panels.append((name, scaled.astype(np.uint8), lo, hi))
    return colour_bar.contact_sheet(panels, columns=columns, tile_px=tile_px, px_mm=ref_px_mm)

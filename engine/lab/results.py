"""The result images the lab shows and exports, by name, from a ``Products``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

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
                  tile_px: int = 320, levels: dict | None = None) -> np.ndarray:
    """Every image side by side with its name: (rows, cols) uint8, one tile per image.

    Each image is scaled to fit ``tile_px`` (aspect kept) and shown from its ``levels[name]``
    ``(lo, hi)`` (default: ``auto_levels``); NaN is black. ``columns`` defaults to
    ceil(sqrt(n)).
    """
    if not images:
        raise SacError("nothing to put on a contact sheet yet: run an acquisition or open a session")
    names = list(images)
    columns = int(np.ceil(np.sqrt(len(names)))) if columns is None else int(columns)
    label_px = 22
    grid_rows = -(-len(names) // columns)
    sheet = np.zeros((grid_rows * (tile_px + label_px), columns * tile_px), np.uint8)
    for k, name in enumerate(names):
        image = np.asarray(images[name], np.float32)
        lo, hi = (levels or {}).get(name) or auto_levels(image)
        scaled = np.clip((np.nan_to_num(image, nan=lo) - lo) / (hi - lo), 0, 1) * 255
        zoom = tile_px / max(image.shape)
        size = (max(1, round(image.shape[1] * zoom)), max(1, round(image.shape[0] * zoom)))
        tile = cv2.resize(scaled.astype(np.uint8), size, interpolation=cv2.INTER_AREA
                          if zoom < 1 else cv2.INTER_NEAREST)
        r, c = divmod(k, columns)
        top, left = r * (tile_px + label_px), c * tile_px
        sheet[top + label_px:top + label_px + tile.shape[0], left:left + tile.shape[1]] = tile
        cv2.putText(sheet, name, (left + 4, top + label_px - 6), cv2.FONT_HERSHEY_SIMPLEX,
                    0.5, 255, 1, cv2.LINE_AA)
    return sheet

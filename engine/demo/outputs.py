"""Writing the demo's images, contact sheet and report."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from engine.imageio import to_display_u8, write_png
from engine.tiffio import write_tiff
from engine.pipeline.products import filled
from engine.recon.estimate import Estimate
from engine.storage.atomic import write_json


def display(image, valid=None) -> np.ndarray:
    """uint8 display copy: never-extracted pixels filled from neighbours, negatives clamped to
    0 (display only), the 99.5th percentile to white."""
    if isinstance(image, Estimate):
        image, valid = filled(image), image.valid
        valid = valid | (image != 0)
    img = np.where(valid, image, 0.0) if valid is not None else np.asarray(image, np.float32)
    img = np.maximum(img, 0.0)
    ref = img[valid] if valid is not None and valid.any() else img
    white = float(np.percentile(ref, 99.5)) if ref.size else 1.0
    return to_display_u8(img, white=max(white, 1e-12))


def write_image(out: Path, name: str, image, valid=None, *, ref_px_mm: float | None = None) -> np.ndarray:
    """``name.png`` (display) and ``name.tif`` (raw float32 values, NaN where invalid) in ``out``.

    ``ref_px_mm`` : pixel size on the reference plane, recorded in the TIFF for Fiji/napari.
    """
    raw = image.image if isinstance(image, Estimate) else np.asarray(image, np.float32)
    if isinstance(image, Estimate):
        valid = image.valid
    shown = display(image if isinstance(image, Estimate) else raw, valid)
    write_png(out / f"{name}.png", shown)
    write_tiff(out / f"{name}.tif", np.where(valid, raw, np.nan).astype(np.float32) if valid is not None
               else raw.astype(np.float32), axes="YX", pixel_mm=ref_px_mm)
    return shown


def contact_sheet(tiles: list[tuple[str, np.ndarray]], *, columns: int = 4, size_px: int = 256) -> np.ndarray:
    """A labelled grid of uint8 images."""
    rows = -(-len(tiles) // columns)
    label_h = 22
    sheet = np.full((rows * (size_px + label_h), columns * size_px), 40, np.uint8)
    for i, (label, img) in enumerate(tiles):
        r, c = divmod(i, columns)
        h, w = img.shape[:2]
        scale = size_px / max(h, w)
        thumb = cv2.resize(img, (int(w * scale), int(h * scale)), interpolation=cv2.INTER_AREA)
        y0, x0 = r * (size_px + label_h) + label_h, c * size_px
        sheet[y0:y0 + thumb.shape[0], x0:x0 + thumb.shape[1]] = thumb
        cv2.putText(sheet, label, (x0 + 4, y0 - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, 255, 1, cv2.LINE_AA)
    return sheet


def product_images(products, mattes: dict | None = None) -> list[tuple[str, object]]:
    """The labelled images of a ``Products`` (single views from its central camera)."""
    from engine.pipeline.products import single_view

    cam = products.camera
    images = [("floodlit (one view)", single_view(products.floodlit, cam)), ("SAP", products.sap)]
    images += [(f"confocal {name}", single_view(est, cam)) for name, est in products.confocal.items()]
    images += [("confocal + SAP", products.confocal_sap), ("direct", single_view(products.direct, cam)),
               ("global", single_view(products.global_, cam))]
    return images + list((mattes or {}).items())


def write_outputs(out: Path, images, report: dict, *, ref_px_mm: float | None = None) -> None:
    """Every image (PNG + float TIFF at ``ref_px_mm`` per pixel), a labelled contact sheet and
    ``report.json``."""
    out.mkdir(parents=True, exist_ok=True)
    tiles = []
    for label, image in images:
        name = label.replace(" ", "-").replace("(", "").replace(")", "").replace("+", "plus")
        tiles.append((label, write_image(out, name, image, ref_px_mm=ref_px_mm)))
    write_png(out / "contact-sheet.png", contact_sheet(tiles))
    write_report(out, report)


def _json_ready(value):
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_report(out: Path, report: dict) -> Path:
    path = out / "report.json"
    write_json(path, _json_ready(report), indent=2, what="report")
    return path

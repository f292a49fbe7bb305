"""Writing the demo's images, contact sheet and report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.colour_bar import contact_sheet
from engine.errors import SacError
from engine.imageio import to_display_u8, write_png
from engine.tiffio import write_tiff
from engine.pipeline.products import filled
from engine.recon.estimate import Estimate
from engine.storage.atomic import write_json


def display(image, valid=None) -> tuple[np.ndarray, float]:
    """(uint8 display copy, its white level): never-extracted pixels filled from neighbours,
    negatives clamped to 0 (display only), the 99.5th percentile to white."""
    if isinstance(image, Estimate):
        image, valid = filled(image), image.valid
        valid = valid | (image != 0)
    img = np.where(valid, image, 0.0) if valid is not None else np.asarray(image, np.float32)
    img = np.maximum(img, 0.0)
    ref = img[valid] if valid is not None and valid.any() else img
    white = max(float(np.percentile(ref, 99.5)) if ref.size else 1.0, 1e-12)
    return to_display_u8(img, white=white), white


def measured(image, valid=None) -> np.ndarray:
    """(rows, cols) float32 raw values of an image or ``Estimate``, NaN where invalid."""
    raw = image.image if isinstance(image, Estimate) else np.asarray(image, np.float32)
    if isinstance(image, Estimate):
        valid = image.valid
    return (np.where(valid, raw, np.nan) if valid is not None else raw).astype(np.float32)


def write_image(out: Path, name: str, image, valid=None, *, ref_px_mm: float | None = None,
                tiff: bool = True) -> tuple[np.ndarray, float]:
    """``name.png`` (display) and ``name.tif`` (raw float32 values, NaN where invalid) in
    ``out``; returns the display copy and its white level.

    ``ref_px_mm`` : pixel size on the reference plane, recorded in the TIFF for Fiji/napari.
    ``tiff`` : False writes only the PNG (the values go into an OME-Zarr store instead).
    """
    raw = image.image if isinstance(image, Estimate) else np.asarray(image, np.float32)
    if isinstance(image, Estimate):
        valid = image.valid
    shown, white = display(image if isinstance(image, Estimate) else raw, valid)
    write_png(out / f"{name}.png", shown)
    if tiff:
        write_tiff(out / f"{name}.tif", measured(image, valid), axes="YX", pixel_mm=ref_px_mm)
    return shown, white


def product_images(products, mattes: dict | None = None) -> list[tuple[str, object]]:
    """The labelled images of a ``Products`` (single views from its central camera)."""
    from engine.pipeline.products import single_view

    cam = products.camera
    images = [("floodlit (one view)", single_view(products.floodlit, cam)), ("SAP", products.sap)]
    images += [(f"confocal {name}", single_view(est, cam)) for name, est in products.confocal.items()]
    images += [("confocal + SAP", products.confocal_sap), ("direct", single_view(products.direct, cam)),
               ("global", single_view(products.global_, cam))]
    return images + list((mattes or {}).items())


OUTPUT_FORMATS = ("tiff", "ome-zarr")
RESULT_STORE = "images.ome.zarr"


def image_name(label: str) -> str:
    """The file (or store image) name of a labelled image: ``confocal + SAP`` -> ``confocal-plus-SAP``."""
    return label.replace(" ", "-").replace("(", "").replace(")", "").replace("+", "plus")


def write_outputs(out: Path, images, report: dict, *, ref_px_mm: float | None = None,
                  format: str = "tiff") -> None:
    """Every image (PNG + float TIFF at ``ref_px_mm`` per pixel), a labelled contact sheet and
    ``report.json``.

    ``format="ome-zarr"`` writes the float values into one OME-Zarr store ``images.ome.zarr``
    instead of the TIFFs (``engine.omezarr``: the first confocal image at the root, the others
    as child images, ``y, x`` in mm); the PNGs and the contact sheet stay."""
    if format not in OUTPUT_FORMATS:
        raise SacError(f"--format must be one of {', '.join(OUTPUT_FORMATS)}, got {format!r}")
    out.mkdir(parents=True, exist_ok=True)
    panels = []
    for label, image in images:
        shown, white = write_image(out, image_name(label), image, ref_px_mm=ref_px_mm,
                                   tiff=format == "tiff")
        panels.append((label, shown, 0.0, white))
    if format == "ome-zarr":
        write_result_store(out / RESULT_STORE, images, ref_px_mm=ref_px_mm)
    # each panel's own levels printed on it, and a scale bar on the reference plane
    write_png(out / "contact-sheet.png", contact_sheet(panels, columns=4, px_mm=ref_px_mm,
                                                      unit="(linear)"))
    write_report(out, report)


def write_result_store(path: Path, images, *, ref_px_mm: float | None) -> Path:
    """The labelled images as one OME-Zarr store: the first confocal one at the root."""
    from engine.omezarr.write import Grid, VolumeWriter

    values = [(label, measured(image)) for label, image in images]
    first = next((i for i, (label, _) in enumerate(values) if label.startswith("confocal")), 0)
    values.insert(0, values.pop(first))
    with VolumeWriter(path, kind="result") as writer:
        for index, (label, data) in enumerate(values):
            name = "" if index == 0 else image_name(label)
            writer.create(name, Grid(ref_px_mm or 1.0, data.shape), label=label,
                          values="float32 as in the TIFF of that name, NaN where not measured"
                          + ("" if ref_px_mm else "; pixel size unknown (1 mm written)"))
            writer.write(name, data)
        return writer.commit()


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

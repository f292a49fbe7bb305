"""Results written to disk as the operator asks: float TIFF (values kept) or PNG (display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.imageio import write_preview_png
from engine.tiffio import write_tiff

EXPORT_SUFFIXES = (".tif", ".tiff", ".png")


def export_image(path, image: np.ndarray, *, white: float | None = None,
                 black: float = 0.0, ref_px_mm: float | None = None) -> Path:
    """Write ``image`` (rows, cols) to ``path``; the suffix picks the format.

    .tif/.tiff : uint8/uint16 as they are, anything else as float32 (the reconstruction's
    values, NaN kept), with the pixel size ``ref_px_mm`` (mm on the reference plane) for
    Fiji/napari. .png : 8-bit preview from ``black`` to ``white`` (default: 0 to the 99.5th
    percentile).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        raise SacError(f"export file {path.name!r} must end in {', '.join(EXPORT_SUFFIXES)}")
    image = np.asarray(image)
    if image.ndim != 2:
        raise SacError(f"only single images can be exported, got shape {image.shape}")
    if not path.parent.is_dir():
        raise SacError(f"export folder {str(path.parent)!r} does not exist")
    if suffix == ".png":
        write_preview_png(path, image, white=white, black=black)
    else:
        data = image if image.dtype in (np.uint8, np.uint16) else image.astype(np.float32)
        write_tiff(path, data, axes="YX", pixel_mm=ref_px_mm, what="export")
    return path

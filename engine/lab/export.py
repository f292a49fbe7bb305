"""Results written to disk as the operator asks: float TIFF (values kept) or PNG (display)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from engine.errors import SacError
from engine.imageio import _atomic_write, write_preview_png, write_tiff16

EXPORT_SUFFIXES = (".tif", ".tiff", ".png")


def export_image(path, image: np.ndarray, *, white: float | None = None) -> Path:
    """Write ``image`` (rows, cols) to ``path``; the suffix picks the format.

    .tif/.tiff : uint8/uint16 as they are, anything else as float32 (the reconstruction's
    values, NaN kept). .png : 8-bit preview scaled by ``white`` (default: 99.5th percentile).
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
        write_preview_png(path, image, white=white)
    elif image.dtype in (np.uint8, np.uint16):
        write_tiff16(path, image)
    else:
        ok, encoded = cv2.imencode(".tif", np.ascontiguousarray(image, np.float32))
        if not ok:
            raise SacError(f"could not encode {path} as TIFF")
        _atomic_write(path, encoded)
    return path

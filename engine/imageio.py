"""Reading images with clear errors, and writing PNG previews (TIFF data: ``engine.tiffio``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from engine.errors import SacError
from engine.storage.atomic import write_bytes
# Reading goes through the guarded reader (header size checked before decoding, files cut
# short refused): the one door for images from outside.
from engine.storage.images import read_image


__all__ = ["read_image", "to_display_u8", "write_png", "write_preview_png"]


def _atomic_write(path: Path, encoded: np.ndarray) -> None:
    write_bytes(path, encoded.tobytes(), what="image")


def to_display_u8(image: np.ndarray, *, white: float | None = None, black: float = 0.0) -> np.ndarray:
    """Scale an image to uint8 for display: ``black`` -> 0, ``white`` -> 255 (default: 99.5th percentile)."""
    img = np.asarray(image, np.float32)
    finite = np.isfinite(img)
    if white is None:
        white = float(np.percentile(img[finite], 99.5)) if finite.any() else 1.0
    scale = 255.0 / max(white - black, 1e-12)
    return np.clip((np.where(finite, img, 0) - black) * scale, 0, 255).astype(np.uint8)


def write_png(path: Path, image: np.ndarray) -> Path:
    """Write a uint8/uint16 image (grey or BGR) as PNG, atomically; a failed encode is a SacError."""
    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise SacError(f"could not encode {path} as PNG")
    _atomic_write(path, encoded)
    return Path(path)


def write_preview_png(path: Path, image: np.ndarray, *, white: float | None = None, black: float = 0.0) -> None:
    ok, encoded = cv2.imencode(".png", to_display_u8(image, white=white, black=black))
    if not ok:
        raise SacError(f"could not encode {path} as PNG")
    _atomic_write(path, encoded)

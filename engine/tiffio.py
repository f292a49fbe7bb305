"""TIFF files with their physics, through ``tifffile``, readable by Fiji, napari and plain tifffile.

One compression policy everywhere: **uncompressed**. Plain ``tifffile`` (no ``imagecodecs``),
OpenCV, ImageJ's own opener and napari read it; and it is the fastest to write: camera frames
are written while the bench runs, and deflate, which halves a 12-bit frame in uint16, took about
0.5 s per 1152x1152 frame here (float32 stacks shrink only about 1.1x). See docs/files.md.

Every file carries ImageJ metadata:

- result images and stacks: pixel size in mm on the reference plane (``XResolution`` /
  ``YResolution`` in pixels per mm, ``unit=mm``), axes (``YX``, ``ZYX``), and for a focal
  sweep the z-spacing (``spacing``, mm) and the first slice's depth (``zorigin``, in slices);
- camera frames: the raw sensor codes unchanged, the bit depth (``bit_depth`` in the ImageJ
  description) and a display range 0..white level, so a 12-bit frame in uint16 opens bright.

Writes are atomic (``engine.storage``): the file is encoded in memory, then moved into place.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.storage.atomic import write_bytes
from engine.storage.limits import check_memory

IMAGEJ_DTYPES = ("uint8", "uint16", "float32")


@dataclass(frozen=True)
class TiffInfo:
    """What a TIFF written here says about itself (read back by :func:`read_tiff_info`).

    ``pixel_mm`` is None for files in device pixels (camera frames); ``z_spacing_mm`` and
    ``z_origin_mm`` only for stacks; ``bit_depth`` only for camera frames.
    """

    axes: str
    shape: tuple[int, ...]
    dtype: str
    unit: str | None
    pixel_mm: float | None
    z_spacing_mm: float | None
    z_origin_mm: float | None
    bit_depth: int | None
    compression: str

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if v is not None} | {"shape": list(self.shape)}


def encode_tiff(data: np.ndarray, *, axes: str, pixel_mm: float | None = None,
                z_spacing_mm: float | None = None, z_origin_mm: float | None = None,
                bit_depth: int | None = None, info: dict | None = None) -> bytes:
    """The bytes of an uncompressed ImageJ TIFF of ``data``.

    Parameters
    ----------
    data : uint8, uint16 or float32 array of shape matching ``axes`` (``YX``, ``ZYX``, ``YXS``
        for colour uint8 (rows, cols, 3)).
    axes : ImageJ axes order of ``data``.
    pixel_mm : size of one pixel in mm on the reference plane (None: device pixels).
    z_spacing_mm : distance in mm between consecutive Z slices.
    z_origin_mm : depth of the first Z slice in mm (ImageJ's origin is in slices).
    bit_depth : significant bits of integer camera codes (12 in uint16); sets the display range.
    info : further ``key=value`` pairs for the ImageJ description (plain numbers or strings).
    """
    import tifffile

    data = np.asarray(data)
    if data.dtype.name not in IMAGEJ_DTYPES:
        raise SacError(f"cannot write {data.dtype} as an ImageJ TIFF; expected {', '.join(IMAGEJ_DTYPES)}")
    if data.ndim != len(axes):
        raise SacError(f"TIFF axes {axes!r} do not match an array of shape {data.shape}")
    metadata: dict = {"axes": axes}
    kwargs: dict = {}
    if pixel_mm is not None:
        if not (np.isfinite(pixel_mm) and pixel_mm > 0):
            raise SacError(f"pixel size must be a positive number of mm, got {pixel_mm!r}")
        kwargs["resolution"] = (1.0 / pixel_mm, 1.0 / pixel_mm)
        metadata["unit"] = "mm"
    if z_spacing_mm is not None:
        metadata["spacing"] = float(z_spacing_mm)
        if z_origin_mm is not None and z_spacing_mm:
            metadata["zorigin"] = -float(z_origin_mm) / float(z_spacing_mm)
    if bit_depth is not None:
        metadata.update(bit_depth=int(bit_depth), min=0, max=(1 << int(bit_depth)) - 1)
    metadata.update(info or {})
    buf = io.BytesIO()
    tifffile.imwrite(buf, np.ascontiguousarray(data), imagej=True, metadata=metadata,
                     compression=None, **kwargs)
    return buf.getvalue()


def write_tiff(path: Path, data: np.ndarray, *, axes: str = "YX", what: str = "image",
               **physics) -> Path:
    """Write ``encode_tiff(data, axes=axes, **physics)`` to ``path`` atomically."""
    path = Path(path)
    write_bytes(path, encode_tiff(data, axes=axes, **physics), what=what)
    return path


def read_tiff(path: Path, *, what: str = "TIFF") -> np.ndarray:
    """The array of a TIFF (any page count); a missing or unreadable file is a SacError."""
    import tifffile

    try:
        with tifffile.TiffFile(str(path)) as tif:
            series = tif.series[0]
            # the header's size against the free memory before the pages are read
            check_memory(2 * int(np.prod(series.shape)) * series.dtype.itemsize,
                         what=f"reading {what} file {path}")
            return series.asarray()
    except SacError:
        raise
    except FileNotFoundError:
        raise SacError(f"{what} file not found: {path}") from None
    except Exception as exc:  # tifffile raises many kinds for damaged files
        raise SacError(f"{what} file {path} could not be read ({type(exc).__name__}: {exc})") from None


def read_tiff_info(path: Path) -> TiffInfo:
    """Axes, shape, pixel size, z-spacing and bit depth as recorded in a TIFF's tags."""
    import tifffile

    try:
        with tifffile.TiffFile(str(path)) as tif:
            series, page = tif.series[0], tif.pages[0]
            ij = tif.imagej_metadata or {}
            unit = ij.get("unit")
            pixel_mm = None
            if unit == "mm" and "XResolution" in page.tags:
                num, den = page.tags["XResolution"].value
                pixel_mm = den / num if num else None
            spacing = ij.get("spacing")
            z_origin = None
            if spacing is not None and "zorigin" in ij:
                z_origin = -float(ij["zorigin"]) * float(spacing)
            return TiffInfo(axes=series.axes, shape=tuple(series.shape), dtype=series.dtype.name,
                            unit=unit, pixel_mm=pixel_mm,
                            z_spacing_mm=None if spacing is None else float(spacing),
                            z_origin_mm=z_origin,
                            bit_depth=int(ij["bit_depth"]) if "bit_depth" in ij else None,
                            compression=page.compression.name.lower())
    except FileNotFoundError:
        raise SacError(f"TIFF file not found: {path}") from None
    except Exception as exc:
        raise SacError(f"TIFF file {path} could not be read ({type(exc).__name__}: {exc})") from None

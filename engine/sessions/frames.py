"""Frame files of a session: written whole or not at all, read back with validation.

A frame is encoded in memory, written to ``<name>.tmp``, fsynced and ``os.replace``d, so a
file with a frame's final name is always complete; its size and CRC-32 go into the journal so a
reader can tell a whole file from a damaged one. Camera frames are stored as uncompressed ImageJ TIFF
(``engine.tiffio``: raw codes, the bit depth recorded) in the camera's own dtype (16-bit for 16-bit cameras, 8-bit for 8-bit ones, 32-bit float for
adapters that deliver linear float images), one file per physical camera; a frame that came
from a RAW file (``CapturedFrame.source_path``) is stored as that file, copied byte for byte,
and decoded linearly again when read.
"""

from __future__ import annotations

import zlib
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from engine.base.frames import STORED_DTYPES, FrameFormat, as_stack
from engine.devices.raw_linear import is_raw_path
from engine.errors import SacError
from engine.storage.atomic import write_bytes
from engine.tiffio import encode_tiff
from engine.storage.json_reader import read_bytes
# A stored frame of the largest image sac accepts (3 channels of float32), with room to spare.
from engine.storage.images import MAX_IMAGE_FILE_BYTES as MAX_FRAME_FILE_BYTES, decode_image

IMAGE_SUFFIXES = (".tiff", ".tif", ".png")


def write_frame(frames_dir: Path, stem: str, stack: np.ndarray, *, source_path: str | None = None,
                fsync: bool = True, bit_depth: int | None = None) -> dict:
    """Write one step's frame; return its journal fields.

    Parameters
    ----------
    frames_dir : the session's frames folder.
    stem : file stem (``Step.name``).
    stack : (count, rows, cols[, channels]) as returned by ``as_stack``.
    source_path : the RAW file the camera read, copied as delivered instead of ``stack``.
    bit_depth : significant bits of integer codes (12 in uint16), recorded in the TIFF.

    Returns
    -------
    {"files": [relative to the session folder], "bytes": [...], "crc32": [...],
    "format": "tiff" | "raw", "shape": [...], "dtype": str}
    """
    rel_dir = frames_dir.name
    files, sizes, crcs = [], [], []
    if source_path is not None and is_raw_path(source_path):
        data = Path(source_path).read_bytes()
        name = stem + Path(source_path).suffix.lower()
        write_bytes(frames_dir / name, data, fsync=fsync, what="frame")
        files, sizes, crcs, kind = [f"{rel_dir}/{name}"], [len(data)], [zlib.crc32(data)], "raw"
    else:
        kind = "tiff"
        for k, image in enumerate(stack):
            data = _encode(image, bit_depth=bit_depth, stem=stem)
            name = f"{stem}.tiff" if len(stack) == 1 else f"{stem}_c{k}.tiff"
            write_bytes(frames_dir / name, data, fsync=fsync, what="frame")
            files.append(f"{rel_dir}/{name}")
            sizes.append(len(data))
            crcs.append(zlib.crc32(data))
    return {"files": files, "bytes": sizes, "crc32": crcs, "format": kind,
            "shape": list(stack.shape), "dtype": stack.dtype.name}


@lru_cache(maxsize=16)
def _grey_header(shape: tuple[int, int], dtype: str, bit_depth: int | None) -> bytes | None:
    """The bytes tifffile writes before the pixels of an uncompressed ImageJ TIFF of one grey
    frame of ``shape`` and ``dtype``, or None if they depend on the pixel values.

    For one uncompressed page they do not (the pixels are the file's last bytes), so frames
    are the header and their raw bytes: a tenth of tifffile's time per frame, which at the
    camera's rate was CPU taken from the camera (bench_pylon: 2 % of an emulated camera's
    rate). Checked here on two frames (zeros, a ramp); otherwise frames go through tifffile.
    """
    ramp = np.arange(int(np.prod(shape)), dtype=np.float64).reshape(shape)
    frames = (np.zeros(shape, dtype), (ramp % 251 + 3).astype(dtype))  # byte order shows too
    encoded = [encode_tiff(f, axes="YX", bit_depth=bit_depth) for f in frames]
    size = frames[0].nbytes
    head = encoded[0][:-size]
    if any(e[:-size] != head or e[-size:] != f.tobytes() for e, f in zip(encoded, frames)):
        return None
    return head


def step_file_bytes(fmt) -> int:
    """Bytes of one step's frame files (one uncompressed TIFF per physical camera of the
    ``FrameFormat`` ``fmt``), for planning the disk before an acquisition."""
    shape = (*fmt.shape_rc, fmt.channels) if fmt.channels > 1 else tuple(fmt.shape_rc)
    pixels = int(np.prod(shape)) * np.dtype(fmt.dtype).itemsize
    head = _grey_header(tuple(fmt.shape_rc), fmt.dtype, 12 if fmt.dtype == "uint16" else None) \
        if fmt.channels == 1 and fmt.dtype in STORED_DTYPES else None
    return int(fmt.count) * (pixels + (len(head) if head is not None else 4096))


def _encode(image: np.ndarray, *, bit_depth: int | None, stem: str) -> bytes:
    """Uncompressed TIFF bytes: grey frames as ImageJ TIFF with the bit depth (the same bytes
    as ``engine.tiffio.encode_tiff``); colour frames through OpenCV, whose reader gives back the
    same BGR channel order."""
    if image.ndim == 2:
        depth = bit_depth if image.dtype.kind == "u" else None
        head = (_grey_header(image.shape, image.dtype.name, depth)
                if image.dtype.name in STORED_DTYPES else None)
        if head is None:
            return encode_tiff(image, axes="YX", bit_depth=depth)
        return head + np.ascontiguousarray(image).tobytes()
    ok, buf = cv2.imencode(".tiff", np.ascontiguousarray(image), [cv2.IMWRITE_TIFF_COMPRESSION, 1])
    if not ok:
        raise SacError(f"frame {stem}: OpenCV could not encode a TIFF of {image.dtype}")
    return buf.tobytes()


def read_frame_file(path: Path, *, what: str) -> bytes:
    """A frame file's bytes; a folder, FIFO or device in its place is a ``SacError`` (a FIFO
    would block the read forever)."""
    return read_bytes(path, what=what, max_bytes=MAX_FRAME_FILE_BYTES)


def file_is_whole(path: Path, size: int, crc: int) -> bool:
    """True when ``path`` is a regular file with exactly ``size`` bytes and CRC-32 ``crc``."""
    try:
        if not path.is_file() or path.stat().st_size != size:
            return False
        return zlib.crc32(read_frame_file(path, what="frame")) == crc
    except (OSError, SacError):
        return False


def decode_file(path: Path, data: bytes, *, raw_mode: str = "green") -> np.ndarray:
    """Decode a stored frame file: TIFF/PNG as stored, RAW linearly (``raw_linear``)."""
    if is_raw_path(path):
        from engine.devices.raw_linear import decode_raw_linear

        return decode_raw_linear(path, mode=raw_mode)
    return decode_image(data, label=f"frame file {path.name}")


def read_stack(paths: list[Path], fmt: FrameFormat, *, checks=None, raw_mode: str = "green",
               what: str) -> np.ndarray:
    """Read a step's files into (count, rows, cols[, channels]) and validate the shape.

    ``checks`` is a list of (size, crc32) per file, from the journal, or None (frames written by
    other tools carry none).
    """
    images = []
    for k, path in enumerate(paths):
        data = read_frame_file(path, what=f"{what}:")
        if checks is not None:
            size, crc = checks[k]
            if len(data) != size or zlib.crc32(data) != crc:
                raise SacError(f"{what}: {path.name} is damaged ({len(data)} bytes, journal "
                               f"says {size} with another checksum)")
        images.append(decode_file(path, data, raw_mode=raw_mode))
    if len(images) == 1:
        return as_stack(images[0], fmt, what=f"{what} ({paths[0].name})")
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise SacError(f"{what}: its camera files have different shapes {sorted(shapes)}")
    return as_stack(np.stack(images), fmt, what=what)

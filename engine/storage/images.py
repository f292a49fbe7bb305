"""The one door for image files from outside: every TIFF, PNG, JPEG or camera RAW file sac
reads (folder camera, calibration-plan captures, refocus views, session frames, pattern masks,
projector frames) goes through :func:`decode_image` / :func:`read_image` or :func:`open_raw`.

An image file is data from outside: a 1 KB file may claim 100000 x 100000 pixels (OpenCV then
fails with ``cv2.error ... CV_IO_MAX_IMAGE_PIXELS`` or tries to allocate tens of GB), be cut
short by a copy that did not finish (OpenCV and LibRaw then decode garbage, a partial image or
raise their own exceptions), or not be an image at all. Here the header is parsed first and
its size checked against ``engine.storage.limits`` (and the free memory) before anything is
decoded; a file cut short is recognised from its own structure (PNG's IEND chunk, JPEG's end
marker, TIFF's strips inside the file); each refusal is one ``SacError`` naming the file.
"""

from __future__ import annotations

import contextlib
import io
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from engine.errors import SacError
from engine.storage.json_reader import read_bytes
from engine.storage.limits import MAX_IMAGE_PX, check_image_shape, check_memory

# A 120 Mpx image of 3 float32 channels is 1.44 GB; a file larger than that plus its tags is not
# an image sac reads (the same bound the session reader uses for its frame files).
MAX_IMAGE_FILE_BYTES = MAX_IMAGE_PX * 12 + 2**20
FORMATS = "TIFF, PNG or JPEG"

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}  # colour type -> channels OpenCV gives back
_TIFF_MAGICS = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")


@dataclass(frozen=True)
class ImageHeader:
    """What an image file's header claims, before any pixel is decoded."""

    format: str          # "png", "jpeg", "tiff"
    shape_rc: tuple[int, int]
    channels: int
    bytes_per_sample: int
    cut_short: str = ""  # why the file looks cut short ("" when whole)

    @property
    def nbytes(self) -> int:
        rows, cols = self.shape_rc
        return rows * cols * self.channels * self.bytes_per_sample


def _png_header(data: bytes, label: str) -> ImageHeader:
    if len(data) < 33 or data[12:16] != b"IHDR":
        raise SacError(f"{label} is cut short or damaged (no PNG header)")
    cols, rows, depth, colour = struct.unpack(">IIBB", data[16:26])
    if colour not in _PNG_CHANNELS or depth not in (1, 2, 4, 8, 16):
        raise SacError(f"{label} is a damaged PNG (colour type {colour}, bit depth {depth})")
    # IEND closes every whole PNG; a file cut short lacks it (libpng would print its own
    # error and OpenCV return nothing, or a partial image on some builds)
    cut = "" if b"IEND" in data[-64:] else "the PNG has no end chunk"
    return ImageHeader("png", (rows, cols), _PNG_CHANNELS[colour], 2 if depth == 16 else 1, cut)


def _jpeg_header(data: bytes, label: str) -> ImageHeader:
    at, size = 2, len(data)
    while at + 4 <= size:
        if data[at] != 0xFF:
            raise SacError(f"{label} is a damaged JPEG (no marker at byte {at})")
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
            continue
        if marker in (0x01,) or 0xD0 <= marker <= 0xD7:
            at += 2
            continue
        length = struct.unpack(">H", data[at + 2:at + 4])[0]
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            if at + 10 > size:
                break
            precision, rows, cols, channels = struct.unpack(">BHHB", data[at + 4:at + 10])
            # EOI closes every whole JPEG; libjpeg decodes a file cut short to a grey lower
            # part with only a warning, a silent wrong frame
            cut = "" if data.rstrip(b"\x00")[-2:] == b"\xff\xd9" else "the JPEG has no end marker"
            if rows == 0 or channels not in (1, 3, 4):
                raise SacError(f"{label} is a JPEG sac cannot read ({rows} rows declared, "
                               f"{channels} channels)")
            return ImageHeader("jpeg", (rows, cols), 3 if channels != 1 else 1,
                               2 if precision > 8 else 1, cut)
        at += 2 + length
    raise SacError(f"{label} is cut short or damaged (no JPEG frame header)")


def _tiff_header(data: bytes, label: str) -> ImageHeader:
    import tifffile

    try:
        with tifffile.TiffFile(io.BytesIO(data)) as tif:
            page = tif.pages.first
            shape, dtype = tuple(int(n) for n in page.shape), page.dtype
            offsets, counts = page.dataoffsets, page.databytecounts
    except Exception as exc:  # tifffile raises many kinds for damaged files
        raise SacError(f"{label} is not a readable TIFF ({type(exc).__name__})") from None
    if dtype is None or len(shape) < 2:
        raise SacError(f"{label} is a TIFF sac cannot read (shape {shape}, dtype {dtype})")
    # a strip or tile beyond the end: the file was cut short (libtiff would fill zeros or fail)
    whole = offsets and all(counts) and all(o + c <= len(data) for o, c in zip(offsets, counts))
    planar = page.planarconfig == 2 and len(shape) == 3 and shape[0] <= 4
    rows, cols = shape[-2:] if planar or len(shape) == 2 else shape[-3:-1]
    channels = shape[0] if planar else (shape[-1] if len(shape) >= 3 else 1)
    if len(shape) > 3 or channels > 4:
        raise SacError(f"{label} is a TIFF of shape {shape}; expected one grey or colour image")
    return ImageHeader("tiff", (rows, cols), channels, np.dtype(dtype).itemsize,
                       "" if whole else "its image data run past the end of the file")


def image_header(data: bytes, *, label: str) -> ImageHeader:
    """Parse the header of an image file's bytes (``label`` names the file in errors)."""
    if data.startswith(_PNG_SIGNATURE):
        return _png_header(data, label)
    if data.startswith(b"\xff\xd8"):
        return _jpeg_header(data, label)
    if data[:4] in _TIFF_MAGICS:
        return _tiff_header(data, label)
    if not data:
        raise SacError(f"{label} is empty")
    raise SacError(f"{label} is not a {FORMATS} image")


def check_header(header: ImageHeader, *, label: str) -> None:
    """Refuse a header whose size exceeds the limits or the free memory, or a file cut short
    (before decoding)."""
    check_image_shape(header.shape_rc, name=f"{label}: the size its header claims,")
    check_memory(2 * header.nbytes, what=f"decoding {label}")
    if header.cut_short:
        raise SacError(f"{label} is cut short ({header.cut_short}); copy it again")


def decode_image(data: bytes, *, label: str) -> np.ndarray:
    """The pixels of an image file's bytes, as stored (OpenCV ``IMREAD_UNCHANGED``: bit depth
    kept, colour as BGR), after :func:`image_header` and :func:`check_header`."""
    import cv2

    header = image_header(data, label=label)
    check_header(header, label=label)
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    except (cv2.error, MemoryError):
        image = None
    if image is None:
        raise SacError(f"{label} could not be decoded (damaged {header.format.upper()} data)")
    if image.shape[:2] != header.shape_rc:
        raise SacError(f"{label} decodes to {image.shape[1]}x{image.shape[0]} px, its header "
                       f"says {header.shape_rc[1]}x{header.shape_rc[0]}; damaged file")
    return image


def read_image(path, *, what: str = "image") -> np.ndarray:
    """Read a TIFF, PNG or JPEG file unchanged (bit depth kept, colour as BGR); a missing,
    special, oversized, cut-short or corrupt file is one ``SacError`` naming it."""
    path = Path(path)
    data = read_bytes(path, what=what, max_bytes=MAX_IMAGE_FILE_BYTES)
    return decode_image(data, label=f"{what} file {str(path)!r}")


def read_npy(path, *, what: str = "array") -> np.ndarray:
    """A 2-D or 3-D numeric ``.npy`` image, its header's shape checked against the limits
    before the data are read (no pickles; a file cut short is refused)."""
    path = Path(path)
    label = f"{what} file {str(path)!r}"
    if not path.is_file():
        read_bytes(path, what=what)  # the reader's one line: missing, a folder, a FIFO
        raise SacError(f"{label} is not a regular file")
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise SacError(f"{label} is not a readable .npy array ({_reason(exc)})") from None
    if not isinstance(array, np.ndarray) or array.ndim not in (2, 3) or array.dtype.kind not in "biuf":
        raise SacError(f"{label} must hold a 2-D numeric image, got "
                       f"{getattr(array, 'shape', '?')} {getattr(array, 'dtype', '')}")
    check_image_shape(array.shape[:2], name=f"{label}: the size its header claims,")
    return np.array(array)


@contextlib.contextmanager
def open_raw(path, *, what: str = "RAW") -> Iterator[object]:
    """A camera RAW file opened by LibRaw (``rawpy.RawPy``) with its pixels unpacked, after
    its size was checked against the limits; every LibRaw failure (a file cut short:
    ``LibRawIOError``; not a RAW file; damaged data) is one ``SacError`` naming the file.

    Use as ``with open_raw(path) as raw:``; the data are in memory (a FIFO or folder in its
    place is refused by the reader, never opened blocking).
    """
    import rawpy

    path = Path(path)
    label = f"{what} file {path.name}"
    data = read_bytes(path, what=what, max_bytes=MAX_IMAGE_FILE_BYTES)
    try:
        raw = rawpy.imread(io.BytesIO(data))
    except (rawpy.LibRawError, OSError, ValueError) as exc:
        raise SacError(f"{label} could not be read by LibRaw: {_reason(exc)}") from None
    try:
        sizes = raw.sizes
        check_image_shape((sizes.raw_height, sizes.raw_width),
                          name=f"{label}: the sensor size its header claims,")
        check_memory(12 * sizes.raw_height * sizes.raw_width, what=f"decoding {label}")
        try:
            with _quiet_stderr():  # LibRaw prints "Unexpected end of file" for a file cut short
                raw.unpack()
        except (rawpy.LibRawError, OSError, ValueError, MemoryError) as exc:
            raise SacError(f"{label} could not be decoded by LibRaw ({_reason(exc)}); "
                           f"cut short or damaged? copy it again") from None
        with _libraw_errors(label):
            yield raw
    finally:
        raw.close()


@contextlib.contextmanager
def _quiet_stderr():
    """Silence what C libraries print on file descriptor 2 while the block runs (the
    refusal that follows says it in one line)."""
    import os
    import sys

    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _reason(exc: BaseException) -> str:
    reason = exc.args[0] if exc.args else type(exc).__name__
    if isinstance(reason, bytes):
        reason = reason.decode("ascii", "replace")
    return " ".join(str(reason).split()) or type(exc).__name__


@contextlib.contextmanager
def _libraw_errors(label: str):
    """LibRaw reads some data lazily (the visible area, postprocess): its errors there too."""
    import rawpy

    try:
        yield
    except (rawpy.LibRawError, MemoryError) as exc:
        raise SacError(f"{label} could not be decoded by LibRaw ({_reason(exc)}); "
                       f"cut short or damaged? copy it again") from None

"""Hostile image files, a few hundred bytes each: headers claiming huge sizes, files cut short.

Shared by the image reader's tests, the fuzzer and ``scripts/hostile_run.py``.
"""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png_claiming(rows: int, cols: int, *, depth: int = 8, colour: int = 0) -> bytes:
    """A whole PNG (IHDR, a little IDAT, IEND) whose header claims rows x cols pixels."""
    ihdr = struct.pack(">IIBBBBB", cols, rows, depth, colour, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(b"\0" * 64))
            + _chunk(b"IEND", b""))


def jpeg_claiming(rows: int, cols: int) -> bytes:
    """A JPEG made by OpenCV whose frame header is rewritten to claim rows x cols."""
    ok, buf = cv2.imencode(".jpg", np.zeros((8, 8), np.uint8))
    data = bytearray(buf.tobytes())
    at = data.index(b"\xff\xc0")
    data[at + 5:at + 9] = struct.pack(">HH", rows, cols)
    return bytes(data)


def tiff_claiming(rows: int, cols: int, *, bits: int = 16) -> bytes:
    """A little-endian TIFF whose header claims rows x cols pixels and holds no data."""
    entries = [(256, 4, 1, cols), (257, 4, 1, rows), (258, 3, 1, bits), (259, 3, 1, 1),
               (262, 3, 1, 1), (273, 4, 1, 8), (277, 3, 1, 1), (278, 4, 1, rows),
               (279, 4, 1, min(rows * cols * bits // 8, 2**32 - 1))]
    ifd = struct.pack("<H", len(entries)) + b"".join(
        struct.pack("<HHII", tag, kind, count, value) for tag, kind, count, value in entries)
    return b"II*\x00" + struct.pack("<I", 8) + ifd + b"\x00\x00\x00\x00"


def encoded(image: np.ndarray, suffix: str) -> bytes:
    """``image`` encoded by OpenCV (uncompressed for TIFF, so that cutting it short shows)."""
    params = [cv2.IMWRITE_TIFF_COMPRESSION, 1] if suffix in (".tif", ".tiff") else []
    ok, buf = cv2.imencode(suffix, image, params)
    assert ok
    return buf.tobytes()


def bombs() -> dict[str, bytes]:
    """name -> bytes: every hostile image the reader must refuse in one line."""
    ramp = (np.arange(64 * 80) % 251).astype(np.uint8).reshape(64, 80)
    whole = {s: encoded(ramp, s) for s in (".png", ".jpg", ".tiff")}
    return {
        "png 100000x100000": png_claiming(100000, 100000),
        "png 16000x16000 (256 Mpx)": png_claiming(16000, 16000),
        "png 16-bit rgba 12000x12000": png_claiming(12000, 12000, depth=16, colour=6),
        "jpeg 65000x65000": jpeg_claiming(65000, 65000),
        "jpeg 0 rows": jpeg_claiming(0, 100),
        "tiff 100000x100000": tiff_claiming(100000, 100000),
        "tiff 200000x200000": tiff_claiming(200000, 200000),
        "tiff 12000x12000 no data": tiff_claiming(12000, 12000),
        "png cut in half": whole[".png"][:len(whole[".png"]) // 2],
        "png cut by 12 bytes": whole[".png"][:-12],
        "jpeg cut in half": whole[".jpg"][:len(whole[".jpg"]) // 2],
        "jpeg cut by 2 bytes": whole[".jpg"][:-2],
        "tiff cut in half": whole[".tiff"][:len(whole[".tiff"]) // 2],
        "tiff cut by 100 bytes": whole[".tiff"][:-100],
        "png signature only": b"\x89PNG\r\n\x1a\n",
        "tiff magic only": b"II*\x00",
        "empty": b"",
        "text": b"not an image at all\n" * 10,
        "gif": b"GIF89a" + b"\0" * 64,
    }

"""A Motion-JPEG AVI that is a readable video after every frame.

OpenCV's ``VideoWriter`` writes the AVI's sizes and index only on ``release()``: a live run
killed (``kill -9``, a power cut, a closed laptop) left ``video.avi`` with no readable frame.
Here every frame is appended as a ``00dc`` chunk and the header's sizes (RIFF, ``movi``, frame
counts) are rewritten in place right after, so the file on disk always describes the frames
it holds whole; a frame cut short by a kill lies beyond those sizes and is not read. Readers
(FFmpeg, hence OpenCV's ``VideoCapture``, VLC, browsers' players) read such an AVI by walking
its ``movi`` list; :meth:`MjpegAvi.close` adds the ``idx1`` index for players that want one.

Layout (RIFF AVI 1.0, one video stream, JPEG frames, grey or BGR):
``RIFF AVI [LIST hdrl [avih] [LIST strl [strh] [strf]]] [LIST movi [00dc]...] [idx1]``.
"""

from __future__ import annotations

import os
import struct
from fractions import Fraction
from pathlib import Path

import numpy as np

from engine.errors import SacError

_AVIF_HASINDEX = 0x10
_KEYFRAME = 0x10


def _chunk(fourcc: bytes, data: bytes) -> bytes:
    return fourcc + struct.pack("<I", len(data)) + data + (b"\0" if len(data) % 2 else b"")


def _list(kind: bytes, data: bytes) -> bytes:
    return b"LIST" + struct.pack("<I", len(data) + 4) + kind + data


def _header(shape_rc: tuple[int, int], fps: float) -> tuple[bytes, dict[str, int]]:
    """The header bytes up to the ``movi`` list's first chunk, and the offsets to patch."""
    rows, cols = shape_rc
    rate = Fraction(fps).limit_denominator(1000)
    avih = struct.pack("<10I4I", int(round(1e6 / fps)), 0, 0, 0, 0, 0, 1, 0, cols, rows, 0, 0, 0, 0)
    strh = struct.pack("<4s4sIHHIIIIIIIIhhhh", b"vids", b"MJPG", 0, 0, 0, 0, rate.denominator,
                       rate.numerator, 0, 0, 0, 0xFFFFFFFF, 0, 0, 0, cols, rows)
    strf = struct.pack("<IiiHH4sIiiII", 40, cols, rows, 1, 24, b"MJPG", rows * cols * 3, 0, 0, 0, 0)
    hdrl = _list(b"hdrl", _chunk(b"avih", avih) + _list(b"strl", _chunk(b"strh", strh)
                                                         + _chunk(b"strf", strf)))
    head = b"RIFF\0\0\0\0AVI " + hdrl + b"LIST\0\0\0\0movi"
    offsets = {"riff": 4, "avih_flags": 12 + 12 + 8 + 12, "avih_frames": 12 + 12 + 8 + 16,
               "strh_length": 12 + 12 + 8 + len(avih) + 12 + 8 + 32, "movi": len(head) - 12}
    return head, offsets


class MjpegAvi:
    """Append JPEG frames to an AVI that stays readable after each one.

    Parameters
    ----------
    path : the video file (created; an existing file is replaced).
    shape_rc : (rows, cols) of every frame.
    fps : playback frame rate.
    quality : JPEG quality, 1..100.
    """

    def __init__(self, path, *, shape_rc: tuple[int, int], fps: float, quality: int = 90):
        if not fps > 0:
            raise SacError(f"video frame rate {fps!r} must be > 0")
        self.path, self.shape_rc = Path(path), (int(shape_rc[0]), int(shape_rc[1]))
        self.quality = int(quality)
        head, self._at = _header(self.shape_rc, float(fps))
        self._index: list[tuple[int, int]] = []   # (offset in movi, size) per frame
        self._fh = open(self.path, "wb")
        self._fh.write(head)
        self._end = len(head)
        self._patch()

    @property
    def frames(self) -> int:
        return len(self._index)

    def append(self, image: np.ndarray) -> None:
        """Add one uint8 frame, (rows, cols) grey or (rows, cols, 3) BGR, and make the file
        describe it (its chunk is written before the sizes that include it)."""
        import cv2

        image = np.asarray(image)
        if image.dtype != np.uint8 or image.shape[:2] != self.shape_rc:
            raise SacError(f"video frame of {image.shape} {image.dtype}: expected uint8 of "
                           f"{self.shape_rc[0]}x{self.shape_rc[1]}")
        ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        if not ok:
            raise SacError(f"could not encode a frame of {self.path.name} as JPEG")
        data = _chunk(b"00dc", jpeg.tobytes())
        self._fh.seek(self._end)
        self._fh.write(data)
        self._index.append((self._end - (self._at["movi"] + 8), len(jpeg)))
        self._end += len(data)
        self._patch()

    def _patch(self) -> None:
        fh, at = self._fh, self._at
        for offset, value in ((at["avih_frames"], self.frames), (at["strh_length"], self.frames),
                              (at["movi"] + 4, self._end - (at["movi"] + 8)),
                              (at["riff"], self._end - 8)):
            fh.seek(offset)
            fh.write(struct.pack("<I", value))
        fh.flush()  # to the kernel: a killed process leaves what it wrote

    def close(self) -> Path:
        """Add the ``idx1`` index and close the file."""
        if self._fh.closed:
            return self.path
        index = b"".join(b"00dc" + struct.pack("<III", _KEYFRAME, offset, size)
                         for offset, size in self._index)
        self._fh.seek(self._end)
        self._fh.write(_chunk(b"idx1", index))
        riff = self._end + 8 + len(index) - 8
        self._fh.seek(self._at["avih_flags"])
        self._fh.write(struct.pack("<I", _AVIF_HASINDEX))
        self._fh.seek(self._at["riff"])
        self._fh.write(struct.pack("<I", riff))
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        return self.path

    def abandon(self) -> None:
        """Close without the index (the frames written stay readable)."""
        if not self._fh.closed:
            self._fh.close()


def count_readable_frames(path) -> int:
    """Frames OpenCV's ``VideoCapture`` decodes from ``path`` (0 when it cannot open it)."""
    import cv2

    capture = cv2.VideoCapture(str(path))
    count = 0
    try:
        while capture.isOpened():
            ok, _ = capture.read()
            if not ok:
                break
            count += 1
    finally:
        capture.release()
    return count

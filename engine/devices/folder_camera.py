"""A camera that picks up the files tethering software writes into a folder.

gphoto2 (``--capture-tethered``), vendor tools and scanners write one file per exposure; this
adapter polls the folder, waits until a new file's size and modification time have stopped
changing (so a half-written file is never read), then decodes it: camera RAW linearly through
``engine.devices.raw_linear``, TIFF/PNG/JPEG as stored (JPEG with a warning: its codes are not
linear unless the camera response is calibrated). The frame keeps its source path so a session
can store the RAW file as delivered.

The adapter does not trigger the camera: the tethering tool (or the operator) does. Exposure
and gain are whatever the user set on the camera; the values given here are recorded in the
frame metadata only.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from engine.base.ports import CaptureTimeout, CapturedFrame, DeviceError, OpenedInWith
from engine.devices.raw_linear import (MODES, decode_raw_linear, decode_raw_linear_with_levels,
                                       is_raw_path)
from engine.errors import SacError
from engine.imageio import read_image

__all__ = ["FolderCamera", "decode_capture_file", "decode_raw_linear", "read_image_file"]

JPEG_SUFFIXES = frozenset({".jpg", ".jpeg"})
IMAGE_SUFFIXES = frozenset({".tif", ".tiff", ".png"}) | JPEG_SUFFIXES
JPEG_WARNING = ("folder camera: {name} is JPEG, whose codes are not linear in light (tone "
                "curve, compression); confocal ratios are only right once the camera response is "
                "calibrated (sac calibrate measures it); prefer RAW or TIFF")


def _warn_on_stderr(message: str) -> None:
    print(f"sac: warning: {message}", file=sys.stderr, flush=True)
# Names tools use while a file is still being written (rsync, browsers, gphoto2 --filename).
PARTIAL_MARKERS = (".tmp", ".part", ".partial", ".crdownload", "~")


def read_image_file(path, *, colour: bool = False) -> np.ndarray:
    """Read a TIFF, PNG or JPEG frame as stored (uint8/uint16), grey unless ``colour``.

    Returns (rows, cols) grey, or (rows, cols, 3) RGB when ``colour``; a colour file read as
    grey is converted with OpenCV's luma weights. Raises ``SacError`` when it cannot be read.
    """
    image = read_image(path, what="camera")
    if image.dtype not in (np.uint8, np.uint16):
        raise SacError(f"image file {Path(path).name} has dtype {image.dtype}, "
                       "expected 8- or 16-bit")
    if image.ndim == 3 and image.shape[2] == 4:
        image = image[..., :3]  # alpha carries no light
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if colour else \
            cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return np.repeat(image[..., None], 3, axis=2) if colour else image


def _stamp(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns


class FolderCamera(OpenedInWith):
    """A ``Camera`` fed by files appearing in ``folder``.

    Parameters
    ----------
    folder : the watched folder (must exist).
    mode : for RAW files, "green" (half-size linear green, float32) or "demosaic"
        ((rows, cols, 3) linear RGB, float32). TIFF/PNG are returned as stored (uint8/uint16),
        grey for "green", RGB for "demosaic".
    frame_shape : expected shape of ``CapturedFrame.image`` (with the leading count axis of 1);
        a file of another shape raises ``DeviceError``. None: take whatever arrives.
    pattern : glob for the files to consider (default all).
    include_existing : also deliver files already present at ``open`` (oldest first).
    poll_s : polling period.
    stable_s : a file counts as complete once its size and mtime have not changed for this long.
    exposure_s, gain : the camera settings, recorded in the metadata.

    Frames are ``CapturedFrame`` with ``image`` shaped (1, rows, cols) or (1, rows, cols, 3)
    and ``source_path`` the file read.
    """

    def __init__(self, folder, *, mode: str = "green", frame_shape: tuple[int, ...] | None = None,
                 pattern: str = "*", include_existing: bool = False, poll_s: float = 0.05,
                 stable_s: float = 0.25, exposure_s: float = 0.0, gain: float = 1.0,
                 warn=_warn_on_stderr):
        if mode not in MODES:
            raise SacError(f"mode={mode!r} must be one of {', '.join(MODES)}")
        if poll_s <= 0 or stable_s < 0:
            raise SacError(f"poll_s={poll_s} must be > 0 and stable_s={stable_s} >= 0")
        self.folder = Path(folder)
        self.mode = mode
        self.frame_shape = None if frame_shape is None else tuple(int(n) for n in frame_shape)
        self.pattern = pattern
        self.include_existing = include_existing
        self.poll_s = float(poll_s)
        self.stable_s = float(stable_s)
        self.exposure_s = float(exposure_s)
        self.gain = float(gain)
        self.warn = warn  # told once, at the first JPEG frame
        self._warned_jpeg = False
        self._seen: dict[str, tuple[int, int]] = {}  # name -> (size, mtime_ns) when taken
        self._open = False

    # Camera port -----------------------------------------------------------------------
    def open(self) -> None:
        if not self.folder.is_dir():
            raise SacError(f"folder camera: watched folder {self.folder} does not exist")
        self._seen = {} if self.include_existing else \
            {p.name: _stamp(p) for p in self._candidates()[0]}
        self._open = True

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        """Wait for the next new complete file and decode it.

        Raises ``CaptureTimeout`` when none arrives within ``timeout_s``, ``DeviceError`` when
        it has the wrong shape, ``SacError`` when it is not a supported image (e.g. a scanner
        RAW). A file that failed is not offered again.
        """
        if not self._open:
            raise SacError("folder camera: capture() called before open()")
        path, key = self._wait_for_file(timeout_s)
        self._seen[path.name] = key  # a later rewrite under the same name is a new frame
        image, meta = self._decode(path)
        image = image[None]
        if self.frame_shape is not None and image.shape != self.frame_shape:
            raise DeviceError(f"folder camera: {path.name} gives a frame of shape {image.shape}, "
                              f"expected {self.frame_shape}")
        return CapturedFrame(image=image, timestamp_s=time.monotonic(),
                             exposure_s=self.exposure_s, gain=self.gain,
                             source_path=str(path), meta=meta)

    def close(self) -> None:
        self._open = False

    # internals -------------------------------------------------------------------------
    def _candidates(self) -> tuple[list[Path], set[str]]:
        """Readable files, and the suffixes of files skipped as unsupported (JPEG...)."""
        files, skipped = [], set()
        for p in self.folder.glob(self.pattern):
            name = p.name.lower()
            if name.startswith(".") or name.endswith(PARTIAL_MARKERS) or not p.is_file():
                continue
            if is_raw_path(p) or p.suffix.lower() in IMAGE_SUFFIXES:
                files.append(p)
            else:
                skipped.add(p.suffix.lower() or p.name)
        return files, skipped

    def _wait_for_file(self, timeout_s: float) -> tuple[Path, tuple[int, int]]:
        deadline = time.monotonic() + float(timeout_s)
        watched: dict[str, tuple[int, int, float]] = {}  # name -> (size, mtime_ns, since)
        while True:
            now = time.monotonic()
            fresh = []
            files, skipped = self._candidates()
            for p in files:
                try:
                    key = _stamp(p)
                except FileNotFoundError:  # renamed or removed between listing and stat
                    continue
                if self._seen.get(p.name) == key:
                    continue
                if p.name not in watched or watched[p.name][:2] != key:
                    watched[p.name] = (*key, now)
                elif key[0] > 0 and now - watched[p.name][2] >= self.stable_s:
                    fresh.append((key[1], p.name, p, key))
            if fresh:
                _, _, path, key = min(fresh)  # oldest complete file first: order of exposure
                return path, key
            if now >= deadline:
                pending = f"; {len(watched)} file(s) still being written" if watched else ""
                ignored = (f"; ignored files of unsupported type {', '.join(sorted(skipped))} "
                           "(expected camera RAW, TIFF, PNG or JPEG)") if skipped else ""
                raise CaptureTimeout(f"folder camera: no new file in {self.folder} within "
                                     f"{timeout_s:g} s{pending}{ignored}")
            time.sleep(min(self.poll_s, max(deadline - now, 0.0) + 1e-3))

    def _decode(self, path: Path) -> tuple[np.ndarray, dict]:
        image, meta = decode_capture_file(path, mode=self.mode)
        if meta.get("linear") is False:
            if not self._warned_jpeg and self.warn is not None:
                self.warn(JPEG_WARNING.format(name=path.name))
            self._warned_jpeg = True
        return image, meta


def decode_capture_file(path, *, mode: str = "green") -> tuple[np.ndarray, dict]:
    """One captured file as the folder camera delivers it, and its metadata.

    Camera RAW is decoded linearly (``mode`` as in :class:`FolderCamera`: float32, black 0,
    white 1); TIFF/PNG/JPEG as stored (grey for "green", RGB for "demosaic"), JPEG with
    ``meta["linear"] = False``. Raises ``SacError`` naming the file when it cannot be read.
    """
    path = Path(path)
    meta = {"file_name": path.name, "file_size": os.path.getsize(path), "mode": mode}
    if is_raw_path(path):
        image, levels = decode_raw_linear_with_levels(path, mode=mode)
        meta.update(levels, decoded="raw-linear")
    else:
        image = read_image_file(path, colour=mode == "demosaic")
        meta.update(decoded="as-stored")
        if path.suffix.lower() in JPEG_SUFFIXES:
            meta.update(linear=False)
    return image, meta

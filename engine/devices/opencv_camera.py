"""A camera over ``cv2.VideoCapture``: USB/UVC webcams at the bench, video files and image
sequences (``frames/%04d.png``) in tests and for replaying recordings.

Every VideoCapture call runs on one worker thread owned by the adapter (some backends, e.g.
Media Foundation, must be used from the thread that opened them), so ``capture`` can give up
after ``timeout_s`` even when the driver blocks. A frame that arrives after its time-out is
thrown away: it was exposed before the caller gave up and may show the previous projector
frame.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from engine.base.ports import CaptureTimeout, CapturedFrame, DeviceError, OpenedInWith
from engine.devices.controls import ControlRanges, check_choice
from engine.errors import SacError


def _exposure_value(backend: str, exposure_s: float) -> tuple[float | None, float]:
    """(auto-exposure value meaning "manual", CAP_PROP_EXPOSURE value) for ``backend``.

    V4L2 counts exposure in 100 us steps; DirectShow and Media Foundation take log2 seconds;
    others are passed seconds and usually refuse.
    """
    if backend == "V4L2":
        return 1.0, exposure_s * 1e4
    if backend in ("DSHOW", "MSMF"):
        return 0.25, float(round(math.log2(exposure_s)))
    return None, exposure_s


class _Worker:
    """One daemon thread that runs the callables it is given, in order."""

    def __init__(self, name: str):
        self._jobs: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            fn, box, done = job
            try:
                box["value"] = fn()
            except BaseException as exc:  # handed back to the caller's thread
                box["error"] = exc
            done.set()

    def submit(self, fn) -> tuple[dict, threading.Event]:
        box, done = {}, threading.Event()
        self._jobs.put((fn, box, done))
        return box, done

    def stop(self) -> None:
        self._jobs.put(None)


class OpenCVCamera(OpenedInWith):
    """A ``Camera`` over ``cv2.VideoCapture``.

    Parameters
    ----------
    source : device index (int or a string of digits), a video file, an image-sequence pattern
        such as ``"frames/%04d.png"``, or a stream URL.
    colour : deliver (1, rows, cols, 3) RGB instead of (1, rows, cols) grey.
    dtype : "uint8" or "uint16"; for "uint16" OpenCV's conversion to 8-bit BGR is switched off
        where the backend allows (16-bit PNG/TIFF sequences, Y16 cameras).
    frame_shape : required shape including the leading count axis of 1; the adapter asks a live
        camera for that resolution and refuses at ``open`` when it delivers another. None: take
        the source's size.
    exposure_s, gain : applied at ``open`` when given (see ``set_exposure_s``, ``set_gain``).
    flush_frames : frames grabbed and dropped before each capture, so frames the driver
        buffered before the projector changed are not returned (UVC drivers keep 2-4).
    open_timeout_s : time allowed for opening (a stream URL can hang).
    backend : OpenCV backend id (``cv2.CAP_ANY``, ``cv2.CAP_V4L2``, ``cv2.CAP_DSHOW``...).
    capture_factory : callable ``(source, backend) -> VideoCapture``-like; tests inject faults.
    """

    def __init__(self, source, *, colour: bool = False, dtype: str = "uint8",
                 frame_shape: tuple[int, ...] | None = None, exposure_s: float | None = None,
                 gain: float | None = None, flush_frames: int = 0, open_timeout_s: float = 10.0,
                 backend: int = cv2.CAP_ANY, capture_factory=None):
        if isinstance(source, Path):
            source = str(source)
        if isinstance(source, str) and source.strip().isdigit():
            source = int(source)
        if np.dtype(dtype) not in (np.uint8, np.uint16):
            raise SacError(f"dtype={dtype} must be uint8 or uint16")
        if flush_frames < 0:
            raise SacError(f"flush_frames={flush_frames} must be >= 0")
        if exposure_s is not None and not exposure_s > 0:
            raise SacError(f"exposure_s={exposure_s} must be > 0")
        self.source = source
        self.colour = bool(colour)
        self.dtype = np.dtype(dtype)
        self.frame_shape = None if frame_shape is None else tuple(int(n) for n in frame_shape)
        self.flush_frames = int(flush_frames)
        self.open_timeout_s = float(open_timeout_s)
        self.backend = backend
        self._factory = capture_factory or cv2.VideoCapture
        self._wanted = {"exposure_s": exposure_s, "gain": gain}
        self.exposure_s = float(exposure_s or 0.0)
        self.gain = float(gain if gain is not None else 1.0)
        self.applied = {"exposure_s": False, "gain": False}  # what the backend accepted
        self.notes: list[str] = []  # settings the backend refused, for the session log
        self._cap = None
        self._worker: _Worker | None = None
        self._late: tuple[dict, threading.Event] | None = None

    @property
    def is_file_source(self) -> bool:
        return (isinstance(self.source, str) and "://" not in self.source
                and not self.source.startswith("/dev/"))  # /dev/video0 is a live camera

    # Camera port -----------------------------------------------------------------------
    def open(self) -> None:
        """Open the source; raises ``SacError`` when it cannot be opened or has another size."""
        self._worker = _Worker(f"opencv-camera-{self.source}")
        try:
            self._cap = self._run(self._open_capture, self.open_timeout_s, "opening timed out")
        except CaptureTimeout as exc:
            self.close()
            raise SacError(f"camera source {self.source!r} did not open within "
                           f"{self.open_timeout_s:g} s") from exc
        except BaseException:
            self.close()
            raise
        if self._wanted["exposure_s"] is not None:
            self.set_exposure_s(self._wanted["exposure_s"])
        if self._wanted["gain"] is not None:
            self.set_gain(self._wanted["gain"])

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        """Read the next frame: (1, rows, cols) or (1, rows, cols, 3) in ``dtype``.

        Raises ``CaptureTimeout`` after ``timeout_s``, ``DeviceError`` when the source ended,
        returned nothing, or gave a frame of the wrong shape or dtype.
        """
        if self._cap is None:
            raise SacError("opencv camera: capture() called before open()")
        deadline = time.monotonic() + float(timeout_s)
        if self._late is not None:  # a read that timed out earlier: wait for it, drop its frame
            box, done = self._late
            if not done.wait(max(deadline - time.monotonic(), 0.0)):
                raise CaptureTimeout(f"camera {self.source!r}: still blocked in an earlier read")
            self._late = None
        image = self._run(self._read, max(deadline - time.monotonic(), 0.0),
                          f"capture took longer than {timeout_s:g} s")
        stamp = time.monotonic()
        return CapturedFrame(image=image, timestamp_s=stamp, exposure_s=self.exposure_s,
                             gain=self.gain, source_path=None,
                             meta={"source": str(self.source), "backend": self._backend_name(),
                                   "exposure_applied": self.applied["exposure_s"],
                                   "gain_applied": self.applied["gain"]})

    def close(self) -> None:
        cap, self._cap = self._cap, None
        if self._worker is not None:
            if cap is not None:
                self._worker.submit(cap.release)
            self._worker.stop()
            self._worker = None
        self._late = None

    # camera controls ---------------------------------------------------------------------
    # VideoCapture reports no ranges: a value the driver refuses is recorded and noted.
    trigger = "free"  # the driver streams; flush_frames drops what it buffered

    @property
    def pixel_format(self) -> str:
        bits = 8 if self.dtype == np.uint8 else 16
        return f"RGB{bits}" if self.colour else f"Mono{bits}"

    def control_ranges(self) -> ControlRanges:
        return ControlRanges(None, None, (self.pixel_format,), ("free",))

    def set_pixel_format(self, name: str) -> None:
        check_choice("pixel format", name, (self.pixel_format,),
                     device=f"opencv camera {self.source!r}")

    def set_trigger(self, mode: str) -> None:
        check_choice("trigger", mode, ("free",), device=f"opencv camera {self.source!r}")

    def set_exposure_s(self, exposure_s: float) -> bool:
        """Ask the backend for manual exposure ``exposure_s``; False (and a note) if refused."""
        if not exposure_s > 0:
            raise SacError(f"exposure_s={exposure_s} must be > 0")
        manual, value = _exposure_value(self._backend_name(), float(exposure_s))

        def apply():
            if manual is not None:
                self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, manual)
            return bool(self._cap.set(cv2.CAP_PROP_EXPOSURE, value))
        return self._setting("exposure_s", float(exposure_s), apply)

    def set_gain(self, gain: float) -> bool:
        """Ask the backend for ``gain`` (the backend's own units); False (and a note) if refused."""
        return self._setting("gain", float(gain),
                             lambda: bool(self._cap.set(cv2.CAP_PROP_GAIN, float(gain))))

    def _setting(self, name: str, value: float, apply) -> bool:
        if self._cap is None:
            raise SacError(f"opencv camera: set {name} called before open()")
        ok = self._run(apply, self.open_timeout_s, f"setting {name} timed out")
        setattr(self, name, value)
        self.applied[name] = ok
        if not ok:
            self.notes.append(f"backend {self._backend_name()} of {self.source!r} does not "
                              f"support setting {name}; {value:g} is recorded, not applied")
        return ok

    # worker-thread side ---------------------------------------------------------------------
    def _run(self, fn, timeout_s: float, what: str):
        box, done = self._worker.submit(fn)
        if not done.wait(timeout_s):
            self._late = (box, done)
            raise CaptureTimeout(f"camera {self.source!r}: {what}")
        if "error" in box:
            raise box["error"]
        return box.get("value")

    def _open_capture(self):
        if self.is_file_source and "%" not in str(self.source) \
                and not Path(self.source).exists():
            raise SacError(f"camera source {self.source} does not exist")
        backend = self.backend
        if backend == cv2.CAP_ANY and self.is_file_source and "%" in self.source:
            # OpenCV's own image reader keeps 16-bit files; FFmpeg would cut them to 8 bits.
            backend = cv2.CAP_IMAGES
        cap = self._factory(self.source, backend)
        if not cap.isOpened():
            raise SacError(f"camera source {self.source!r} could not be opened "
                           "(expected a device index, video file, image pattern or URL)")
        if self.dtype == np.uint16:
            cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        if not self.is_file_source:
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # fewer stale frames where supported
            if self.frame_shape is not None:
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.frame_shape[1])
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.frame_shape[2])
        size_rc = (int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)))
        shape = (1, *size_rc) + ((3,) if self.colour else ())
        if self.frame_shape is None:
            self.frame_shape = shape
        elif min(size_rc) > 0 and shape != self.frame_shape:
            cap.release()
            raise SacError(f"camera source {self.source!r} gives frames {size_rc[1]}x"
                           f"{size_rc[0]} (cols x rows), expected frame_shape {self.frame_shape}")
        return cap

    def _backend_name(self) -> str:
        try:
            return self._cap.getBackendName() if self._cap is not None else "closed"
        except (cv2.error, AttributeError):
            return "unknown"

    def _read(self) -> np.ndarray:
        for _ in range(self.flush_frames):
            self._cap.grab()
        ok, image = self._cap.read()
        if not ok or image is None:
            if self.is_file_source:
                raise DeviceError(f"camera source {self.source!r} has no more frames")
            raise DeviceError(f"camera {self.source!r} returned no frame")
        frame = self._convert(image)[None]
        if self.frame_shape is not None and min(self.frame_shape[1:3]) > 0 \
                and frame.shape != self.frame_shape:
            raise DeviceError(f"camera {self.source!r} gave a frame of shape {frame.shape}, "
                              f"expected {self.frame_shape}")
        return frame

    def _convert(self, image: np.ndarray) -> np.ndarray:
        if image.dtype != self.dtype:
            raise DeviceError(f"camera {self.source!r} gave {image.dtype} frames, "
                              f"expected {self.dtype}")
        if image.ndim == 3 and image.shape[2] == 4:
            image = image[..., :3]
        if image.ndim == 3:
            code = cv2.COLOR_BGR2RGB if self.colour else cv2.COLOR_BGR2GRAY
            return cv2.cvtColor(image, code)
        return np.repeat(image[..., None], 3, axis=2) if self.colour else image

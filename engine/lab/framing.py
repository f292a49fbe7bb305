"""Live mode: the camera streams while the projector shows a fixed frame, so the operator can
frame, focus and expose the scene.

``framing_stats`` measures one frame: a focus measure per mirror region (the variance of the
Laplacian over the squared mean, so it does not change with exposure or gain and only
sharpness raises it), the clipped pixels, the brightest code. ``LiveStream`` captures on its
own thread into a one-slot ``LatestSlot`` (a slow display drops frames, never the camera) and
counts frames per second; ``show`` changes what the projector shows between captures.
``live_mode_frame`` builds the projector frames: flood, black, the frame-id card, a focus
target (a fine checker in every region).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from engine.base.ports import DeviceError
from engine.devices.controls import apply_controls
from engine.errors import SacError
from engine.lab.live import LatestSlot

FRAMES = ("flood", "black", "card", "focus-target")


@dataclass(frozen=True)
class FramingStats:
    """One live frame measured.

    focus : (V,) float, the focus measure of each mirror region (higher is sharper).
    clipped : pixels at or above the white level; clipped_fraction of the frame.
    brightest : the largest code in the frame.
    """

    focus: np.ndarray
    clipped: int
    clipped_fraction: float
    brightest: int


def focus_measure(image: np.ndarray) -> float:
    """Variance of the Laplacian over the squared mean of ``image`` (rows, cols): invariant to
    a gain on the image, raised by sharpness; 0 for a flat or dark image."""
    x = np.asarray(image, np.float32)
    mean = float(x.mean())
    if mean <= 0:
        return 0.0
    return float(cv2.Laplacian(x, cv2.CV_32F, ksize=3).var() / (mean * mean))


def framing_stats(image: np.ndarray, regions_rc, *, white_level: int) -> FramingStats:
    """Focus per region and clipping of a camera frame (rows, cols) or (1, rows, cols)."""
    frame = np.asarray(image)
    if frame.ndim == 3 and frame.shape[0] == 1:
        frame = frame[0]
    if frame.ndim != 2:
        raise SacError(f"framing needs one grey camera frame, got shape {frame.shape}")
    focus = np.array([focus_measure(frame[r0:r0 + h, c0:c0 + w]) for r0, c0, h, w in regions_rc])
    clipped = int(np.count_nonzero(frame >= white_level))
    return FramingStats(focus, clipped, clipped / frame.size, int(frame.max()))


def clipped_overlay(image: np.ndarray, *, white_level: int) -> np.ndarray:
    """(rows, cols, 3) uint8: the frame in grey with its clipped pixels red, for display."""
    frame = np.asarray(image)
    frame = frame[0] if frame.ndim == 3 and frame.shape[0] == 1 else frame
    grey = np.clip(frame.astype(np.float32) * (255.0 / max(white_level, 1)), 0, 255).astype(np.uint8)
    rgb = np.repeat(grey[..., None], 3, axis=2)
    rgb[frame >= white_level] = (255, 0, 0)
    return rgb


def live_mode_frame(kind: str, fmt, *, frame_id: dict | None = None, regions_rc=(),
               square_px: int = 4) -> np.ndarray:
    """A projector frame (count, rows, cols) of ``fmt`` for live mode.

    ``flood`` all on, ``black`` all off, ``card`` the frame-id card lit (what the camera must
    see to check frames), ``focus-target`` a checker of ``square_px`` in every projector
    region (fine detail to focus on; the whole frame when the regions are not known yet).
    """
    if kind not in FRAMES:
        raise SacError(f"live frame {kind!r}: expected one of {', '.join(FRAMES)}")
    top = np.iinfo(fmt.dtype).max
    frame = np.zeros(fmt.array_shape, fmt.dtype)
    if kind == "flood":
        frame[:] = top
    elif kind == "card":
        if not frame_id:
            raise SacError("this rig has no frame-id card")
        r0, c0, h, w = frame_id["projector_rc"]
        frame[0, r0:r0 + h, c0:c0 + w] = top
    elif kind == "focus-target":
        rows, cols = fmt.shape_rc
        rr, cc = np.mgrid[:rows, :cols]
        checker = (((rr // square_px) + (cc // square_px)) % 2 * top).astype(fmt.dtype)
        if regions_rc:
            for r0, c0, h, w in regions_rc:
                frame[0, r0:r0 + h, c0:c0 + w] = checker[r0:r0 + h, c0:c0 + w]
        else:
            frame[0] = checker
    return frame


class RateMeter:
    """Frames per second over the last ``window`` frames."""

    def __init__(self, window: int = 30, *, clock=time.monotonic):
        self._times: deque = deque(maxlen=int(window))
        self._clock = clock

    def tick(self) -> None:
        self._times.append(self._clock())

    @property
    def fps(self) -> float | None:
        if len(self._times) < 2 or self._times[-1] == self._times[0]:
            return None
        return (len(self._times) - 1) / (self._times[-1] - self._times[0])


class LiveStream:
    """The camera streaming on a worker thread while the projector shows one frame.

    ``frames`` (a ``LatestSlot``) holds the newest ``CapturedFrame``; ``rate`` the capture
    rate; ``error`` the one-line reason when the stream stopped by itself (camera lost).
    """

    def __init__(self, projector, camera, frame: np.ndarray, *, timeout_s: float = 5.0):
        self.projector, self.camera = projector, camera
        self.frames, self.rate = LatestSlot(), RateMeter()
        self.timeout_s = float(timeout_s)
        self.error: str | None = None
        self._frame, self._changed = frame, True
        self._controls: dict = {}
        self.notes: list[str] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def show(self, frame: np.ndarray) -> None:
        """Show ``frame`` before the next capture."""
        with self._lock:
            self._frame, self._changed = frame, True

    def set_controls(self, **controls) -> None:
        """Exposure, gain... (``engine.devices.controls``) applied between two captures, on the
        stream's thread: a camera is never reconfigured in the middle of a grab."""
        with self._lock:
            self._controls.update(controls)

    def start(self) -> None:
        self.projector.open()
        self.camera.open()
        self._thread = threading.Thread(target=self._run, name="sac-live", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop streaming and close the devices (waits for the capture in flight)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(self.timeout_s + 1.0)
        for device in (self.camera, self.projector):
            try:
                device.close()
            except DeviceError:
                pass

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        frame_id = 0
        while not self._stop.is_set():
            try:
                with self._lock:
                    frame, changed, self._changed = self._frame, self._changed, False
                    controls, self._controls = self._controls, {}
                if controls:
                    try:
                        self.notes.extend(apply_controls(self.camera, controls))
                    except SacError as exc:  # outside the range: say so, keep streaming
                        self.notes.append(str(exc))
                if changed:
                    frame_id += 1
                    self.projector.show(frame, frame_id=frame_id)
                self.frames.put(self.camera.capture(timeout_s=self.timeout_s))
                self.rate.tick()
            except DeviceError as exc:
                self.error = f"live view stopped: {exc}"
                return

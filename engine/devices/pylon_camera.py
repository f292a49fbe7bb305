"""A Basler camera through the pylon SDK (``pypylon``, the optional extra ``sac-confocal[pylon]``).

Opened by serial number or model name; exposure, gain, pixel format and trigger are the
camera-controls protocol (``engine.devices.controls``). Triggers: ``"software"`` fires one
frame per ``capture`` (what a step wants: the frame is exposed after the projector presented),
``"lineN"`` waits for a hardware trigger on that input, ``"free"`` runs free and throws away
the frames exposed before ``capture`` was called.

Pixel formats: Mono8 gives uint8, Mono10/12/16 give uint16 holding 10/12/16 bits (the bit
depth goes into each frame's ``meta`` and so into the journal, with the camera's timestamp and
block id); Bayer formats go through the same linear green-site path as RAW files
(``bayer_mode="green"``: half size, the two green sites averaged) or OpenCV's demosaic
(``"demosaic"``: full-size RGB).

``pypylon`` is imported on ``open`` (and by ``available_cameras``), never on import. Its own
camera emulation (``PYLON_CAMEMU=N`` in the environment) gives N emulated cameras for tests.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from engine.devices.controls import ControlRanges, check_choice, check_value
from engine.base.ports import CaptureTimeout, CapturedFrame, DeviceError, OpenedInWith
from engine.devices.raw_linear import green_half
from engine.errors import SacError

EXTRA_HINT = "pip install 'sac-confocal[pylon]' (or: pip install pypylon)"
BAYER_MODES = ("green", "demosaic")
# pylon's Bayer names give the colours of the first row; OpenCV's aliases name the 2x2 cell.
_BAYER_CELLS = {"BayerRG": "RGGB", "BayerGR": "GRBG", "BayerGB": "GBRG", "BayerBG": "BGGR"}


def _pylon():
    try:
        from pypylon import genicam, pylon
    except ImportError:
        raise SacError(f"the pylon camera needs the pypylon package: {EXTRA_HINT}") from None
    return pylon, genicam


def available_cameras() -> list[dict]:
    """The cameras pylon finds: ``[{"serial", "model", "name"}, ...]`` (imports pypylon)."""
    pylon, _ = _pylon()
    return [{"serial": d.GetSerialNumber(), "model": d.GetModelName(),
             "name": d.GetFriendlyName()} for d in pylon.TlFactory.GetInstance().EnumerateDevices()]


def bits_of(pixel_format: str) -> int:
    """Significant bits of a Mono/Bayer pixel format name (``Mono12`` -> 12)."""
    digits = "".join(ch for ch in pixel_format if ch.isdigit())
    if not (pixel_format.startswith(("Mono", "Bayer")) and digits in ("8", "10", "12", "16")):
        raise SacError(f"pixel format {pixel_format!r}: expected Mono8/10/12/16 or a Bayer "
                       "format (BayerRG8, BayerGB12...)")
    return int(digits)


def _describe(cameras) -> str:
    return ", ".join(f"{c['serial']} ({c['model']})" for c in cameras) or "none"


class PylonCamera(OpenedInWith):
    """A ``Camera`` (with ``CameraControls``) on a Basler camera.

    Parameters
    ----------
    device : serial number or model name; "" takes the only camera (or the first one).
    pixel_format, exposure_s, gain, trigger : applied at ``open`` (None: the camera's own).
    frame_shape : required (1, rows, cols[, 3]) of the delivered frames; the sensor area is set
        to match (twice the size for ``bayer_mode="green"``). None: the camera's current size.
    bayer_mode : "green" or "demosaic" for Bayer formats.
    flush_frames : free-running only: frames dropped after the stale ones, since the frame in
        exposure when ``capture`` is called began before the projector changed.
    """

    def __init__(self, device: str = "", *, pixel_format: str | None = None,
                 exposure_s: float | None = None, gain: float | None = None,
                 trigger: str = "software", frame_shape: tuple[int, ...] | None = None,
                 bayer_mode: str = "green", flush_frames: int = 1):
        if bayer_mode not in BAYER_MODES:
            raise SacError(f"bayer_mode={bayer_mode!r}: expected one of {', '.join(BAYER_MODES)}")
        if pixel_format is not None:
            bits_of(pixel_format)
        self.device = str(device or "").strip()
        self._wanted = {"pixel_format": pixel_format, "trigger": trigger,
                        "exposure_s": exposure_s, "gain": gain}
        self.wanted_shape = None if frame_shape is None else tuple(int(n) for n in frame_shape)
        self.frame_shape = self.wanted_shape
        self.bayer_mode = bayer_mode
        self.flush_frames = int(flush_frames)
        self.exposure_s, self.gain = float(exposure_s or 0.0), float(gain or 0.0)
        self.pixel_format, self.trigger = str(pixel_format or ""), str(trigger)
        self.serial = self.model = ""
        self._cam = None
        self._sdk = None

    # Camera port -----------------------------------------------------------------------
    def open(self) -> None:
        """Find and open the camera, apply the settings, start grabbing."""
        pylon, genicam = self._sdk = _pylon()
        cameras = available_cameras()
        info = self._choose(pylon.TlFactory.GetInstance().EnumerateDevices(), cameras)
        try:
            cam = pylon.InstantCamera(pylon.TlFactory.GetInstance().CreateDevice(info))
            cam.Open()
        except genicam.GenericException as exc:
            raise SacError(f"pylon camera {info.GetSerialNumber()}: could not be opened "
                           f"({_first_line(exc)})") from None
        self._cam = cam
        self.serial, self.model = info.GetSerialNumber(), info.GetModelName()
        try:
            self.set_pixel_format(self._wanted["pixel_format"] or cam.PixelFormat.Value)
            self.set_trigger(self._wanted["trigger"])
            self.set_exposure_s(self._wanted["exposure_s"] or self._exposure_node().Value * 1e-6)
            self.set_gain(self._wanted["gain"] if self._wanted["gain"] is not None
                          else self._gain_node().Value)
            self._start()
        except BaseException:
            self.close()
            raise

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        """One frame, (1, rows, cols) (or (1, rows, cols, 3) demosaiced).

        ``CaptureTimeout`` when no frame came in ``timeout_s``; ``DeviceError`` when the
        camera was closed or disconnected, or the grab failed.
        """
        pylon, genicam = self._sdk or _pylon()
        cam = self._cam
        if cam is None or not cam.IsOpen():
            raise DeviceError(f"{self._name()} was closed (or lost); frames so far are kept")
        ms = max(int(timeout_s * 1000), 1)
        try:
            self._drain()
            if self.trigger == "software":
                cam.WaitForFrameTriggerReady(ms, pylon.TimeoutHandling_ThrowException)
                cam.ExecuteSoftwareTrigger()
            elif self.trigger == "free":
                for _ in range(self.flush_frames):
                    self._retrieve(ms).Release()
            result = self._retrieve(ms)
        except genicam.TimeoutException:
            raise CaptureTimeout(f"{self._name()}: no frame within {timeout_s:g} s") from None
        except genicam.GenericException as exc:
            raise self._lost(exc) from None
        stamp = time.monotonic()
        try:
            if not result.GrabSucceeded():
                raise DeviceError(f"pylon camera {self.serial}: grab failed "
                                  f"({result.GetErrorDescription()})")
            raw = np.array(result.Array, copy=True)
            meta = {"camera": f"pylon:{self.serial}", "model": self.model,
                    "pixel_format": self.pixel_format, "bit_depth": bits_of(self.pixel_format),
                    "camera_timestamp_ticks": int(result.TimeStamp),
                    "block_id": int(result.BlockID),
                    "skipped_frames": int(result.GetNumberOfSkippedImages()),
                    "trigger": self.trigger}
        finally:
            result.Release()
        image = self._convert(raw)
        if self.frame_shape is not None and image.shape != self.frame_shape:
            raise DeviceError(f"pylon camera {self.serial}: frame of shape {image.shape}, "
                              f"expected {self.frame_shape}")
        return CapturedFrame(image, stamp, self.exposure_s, self.gain, meta=meta)

    def close(self) -> None:
        cam, self._cam = self._cam, None
        if cam is None:
            return
        _, genicam = self._sdk
        try:
            if cam.IsGrabbing():
                cam.StopGrabbing()
            cam.Close()
            cam.DestroyDevice()
        except genicam.GenericException:
            pass  # already gone (unplugged): nothing left to release

    # Camera controls ---------------------------------------------------------------------
    def control_ranges(self) -> ControlRanges:
        cam = self._require_open()
        exposure, gain = self._exposure_node(), self._gain_node()
        formats = tuple(f for f in cam.PixelFormat.Symbolics if f.startswith(("Mono", "Bayer"))
                        and _valid_format(f))
        lines = tuple(s.lower() for s in cam.TriggerSource.Symbolics if s.startswith("Line"))
        return ControlRanges((exposure.Min * 1e-6, exposure.Max * 1e-6), (gain.Min, gain.Max),
                             formats, ("software", "free") + lines,
                             gain_unit="dB" if self._node_name("Gain", "GainRaw") == "Gain" else "raw")

    def set_exposure_s(self, exposure_s: float) -> bool:
        value = check_value("exposure_s", exposure_s, self.control_ranges().exposure_s,
                            unit=" s", device=self._name())
        node = self._exposure_node()
        self._while_stopped(lambda: setattr(node, "Value", value * 1e6))
        self.exposure_s = float(node.Value) * 1e-6  # what the camera took (its increment)
        return True

    def set_gain(self, gain: float) -> bool:
        value = check_value("gain", gain, self.control_ranges().gain, device=self._name())
        node = self._gain_node()
        if self._node_name("Gain", "GainRaw") == "GainRaw":
            value = int(round(value))
        self._while_stopped(lambda: setattr(node, "Value", value))
        self.gain = float(node.Value)
        return True

    def set_pixel_format(self, name: str) -> None:
        cam = self._require_open()
        check_choice("pixel format", name, self.control_ranges().pixel_formats, device=self._name())
        self._while_stopped(lambda: setattr(cam.PixelFormat, "Value", name))
        self.pixel_format = name
        self._set_size()  # the delivered shape follows the format (Bayer green: half size)

    def set_trigger(self, mode: str) -> None:
        cam = self._require_open()
        mode = check_choice("trigger", str(mode).lower(), self.control_ranges().triggers,
                            device=self._name())

        def apply():
            cam.TriggerSelector.Value = "FrameStart"
            if mode == "free":
                cam.TriggerMode.Value = "Off"
            else:
                cam.TriggerMode.Value = "On"
                cam.TriggerSource.Value = "Software" if mode == "software" else mode.capitalize()
        self._while_stopped(apply)
        self.trigger = mode

    # internals ---------------------------------------------------------------------------
    def _choose(self, infos, cameras):
        if not cameras:
            raise SacError("no pylon camera found (is it connected and powered? "
                           "PYLON_CAMEMU=1 gives an emulated one)")
        if not self.device:
            return infos[0]
        want = self.device.lower()
        hits = [i for i, c in enumerate(cameras) if want in (c["serial"].lower(), c["model"].lower())]
        if not hits:
            raise SacError(f"pylon camera {self.device!r} not found; available: {_describe(cameras)}")
        if len(hits) > 1:
            raise SacError(f"pylon camera {self.device!r} matches {len(hits)} cameras; give a "
                           f"serial number: {_describe([cameras[i] for i in hits])}")
        return infos[hits[0]]

    def _require_open(self):
        if self._cam is None:
            raise SacError(f"pylon camera {self.device!r}: not open")
        return self._cam

    def _name(self) -> str:
        return f"pylon camera {self.serial or self.device}"

    def _node_name(self, *names) -> str:
        """The first of ``names`` the camera has (SFNC 2 names first, then the older ones)."""
        cam = self._require_open()
        _, genicam = self._sdk
        for name in names:
            node = cam.GetNodeMap().GetNode(name)
            if node is not None and genicam.IsAvailable(node):
                return name
        raise SacError(f"{self._name()} has none of the controls {', '.join(names)}")

    def _exposure_node(self):
        return getattr(self._cam, self._node_name("ExposureTime", "ExposureTimeAbs"))

    def _gain_node(self):
        return getattr(self._cam, self._node_name("Gain", "GainRaw"))

    def _set_size(self) -> None:
        if self.wanted_shape is None:
            self.frame_shape = None
            self.frame_shape = self._convert(np.zeros(self._sensor_rc(), np.uint16)).shape
            return
        rows, cols = self.wanted_shape[1:3]
        if self.pixel_format.startswith("Bayer") and self.bayer_mode == "green":
            rows, cols = 2 * rows, 2 * cols
        cam = self._cam
        for node, value in ((cam.Width, cols), (cam.Height, rows)):
            if not node.Min <= value <= node.Max or (value - node.Min) % node.Inc:
                raise SacError(f"{self._name()} cannot deliver {cols}x{rows} (cols x rows): "
                               f"sensor {cam.Width.Max}x{cam.Height.Max}")
            self._while_stopped(lambda n=node, v=value: setattr(n, "Value", v))

    def _sensor_rc(self) -> tuple[int, int]:
        return int(self._cam.Height.Value), int(self._cam.Width.Value)

    def _start(self) -> None:
        pylon, _ = self._sdk
        strategy = pylon.GrabStrategy_LatestImageOnly if self.trigger == "free" \
            else pylon.GrabStrategy_OneByOne
        self._cam.StartGrabbing(strategy)

    def _while_stopped(self, apply) -> None:
        """Most nodes are writable only while not grabbing: stop, apply, start again."""
        cam = self._cam
        grabbing = cam.IsGrabbing()
        if grabbing:
            cam.StopGrabbing()
        apply()
        if grabbing:
            self._start()

    def _retrieve(self, ms: int):
        pylon, _ = self._sdk
        result = self._cam.RetrieveResult(ms, pylon.TimeoutHandling_Return)
        if result is None or not result.IsValid():
            if self._cam.IsCameraDeviceRemoved():
                raise DeviceError(f"{self._name()} was disconnected")
            raise CaptureTimeout(f"{self._name()}: no frame within {ms / 1000:g} s")
        return result

    def _drain(self) -> None:
        """Drop frames that finished before this capture (a late frame of an earlier step)."""
        pylon, _ = self._sdk
        while self._cam.NumReadyBuffers.Value > 0:
            result = self._cam.RetrieveResult(0, pylon.TimeoutHandling_Return)
            if result is None or not result.IsValid():
                return
            result.Release()

    def _lost(self, exc) -> DeviceError:
        cam = self._cam
        if cam is None or not cam.IsOpen():
            return DeviceError(f"{self._name()} was closed")
        if cam.IsCameraDeviceRemoved():
            return DeviceError(f"{self._name()} was disconnected")
        return DeviceError(f"{self._name()}: {_first_line(exc)}")

    def _convert(self, raw: np.ndarray) -> np.ndarray:
        bits = bits_of(self.pixel_format)
        dtype = np.uint8 if bits == 8 else np.uint16
        raw = raw.astype(dtype, copy=False)
        if not self.pixel_format.startswith("Bayer"):
            return raw[None]
        cell = _BAYER_CELLS[self.pixel_format.rstrip("0123456789")]
        if self.bayer_mode == "demosaic":
            code = getattr(cv2, f"COLOR_Bayer{cell}2RGB")
            return cv2.cvtColor(raw, code)[None]
        white = float(2 ** bits - 1)
        index = np.array([["RGB".index(ch) for ch in cell[:2]], ["RGB".index(ch) for ch in cell[2:]]])
        linear = green_half(raw, index, "RGB", np.zeros(3, np.float32), white, self._name())
        return np.round(np.clip(linear, 0, 1) * white).astype(dtype)[None]


def _valid_format(name: str) -> bool:
    try:
        bits_of(name)
    except SacError:
        return False
    return True


def _first_line(exc) -> str:
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__

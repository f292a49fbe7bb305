"""OpenCV camera against sources the test writes itself: image sequences and a lossless video."""

import threading
import time

import cv2
import numpy as np
import pytest

from engine.devices.opencv_camera import OpenCVCamera
from engine.base.ports import Camera, CaptureTimeout, DeviceError
from engine.errors import SacError


def _sequence(tmp_path, frames, stem="f"):
    for i, f in enumerate(frames):
        assert cv2.imwrite(str(tmp_path / f"{stem}{i:04d}.png"), f)
    return str(tmp_path / f"{stem}%04d.png")


def test_image_sequence_frames_come_back_exactly_then_the_source_ends(tmp_path):
    rng = np.random.default_rng(5)
    frames = [rng.integers(0, 256, (30, 44), dtype=np.uint8) for _ in range(3)]
    cam = OpenCVCamera(_sequence(tmp_path, frames))
    assert isinstance(cam, Camera)
    with cam:
        assert cam.frame_shape == (1, 30, 44)
        for f in frames:
            got = cam.capture(timeout_s=5)
            assert got.image.shape == (1, 30, 44) and got.image.dtype == np.uint8
            np.testing.assert_array_equal(got.image[0], f)
        with pytest.raises(DeviceError, match="no more frames"):
            cam.capture(timeout_s=5)


def test_sixteen_bit_sequence_keeps_its_values(tmp_path):
    rng = np.random.default_rng(6)
    frames = [rng.integers(0, 65536, (20, 24), dtype=np.uint16) for _ in range(2)]
    with OpenCVCamera(_sequence(tmp_path, frames), dtype="uint16") as cam:
        for f in frames:
            np.testing.assert_array_equal(cam.capture().image[0], f)
    with OpenCVCamera(_sequence(tmp_path, frames)) as cam:  # asked for 8-bit, got 16-bit
        with pytest.raises(DeviceError, match="uint16 frames, expected uint8"):
            cam.capture()


def test_lossless_video_in_colour_is_rgb(tmp_path):
    path = str(tmp_path / "clip.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"FFV1"), 30, (32, 24))
    if not writer.isOpened():
        pytest.skip("OpenCV's FFmpeg has no FFV1 encoder here")
    rgb = [np.zeros((24, 32, 3), np.uint8) for _ in range(3)]
    for i, f in enumerate(rgb):
        f[..., i] = 50 + 60 * i  # frame i lights channel i only (R, G, B)
        f[:8, :8] = (255, 128, 7)
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    with OpenCVCamera(path, colour=True) as cam:
        assert cam.frame_shape == (1, 24, 32, 3)
        for f in rgb:
            np.testing.assert_array_equal(cam.capture().image[0], f)
    with OpenCVCamera(path) as cam:  # grey: OpenCV's luma of the same pixels
        np.testing.assert_array_equal(cam.capture().image[0],
                                      cv2.cvtColor(rgb[0], cv2.COLOR_RGB2GRAY))


def test_settings_a_file_backend_refuses_are_reported(tmp_path):
    src = _sequence(tmp_path, [np.zeros((8, 8), np.uint8)] * 2)
    with OpenCVCamera(src, exposure_s=0.01, gain=2.0) as cam:
        assert cam.applied == {"exposure_s": False, "gain": False}
        assert len(cam.notes) == 2 and "exposure_s" in cam.notes[0]
        assert cam.set_exposure_s(0.02) is False
        meta = cam.capture().meta
        assert meta["exposure_applied"] is False and cam.capture().exposure_s == 0.02


class _SlowCapture:
    """A VideoCapture stand-in whose reads take ``delays[i]`` seconds; frame i is filled with i."""

    def __init__(self, delays):
        self.delays = list(delays)
        self.reads = 0
        self.thread_ids = set()

    def isOpened(self):
        return True

    def get(self, prop):
        return {cv2.CAP_PROP_FRAME_HEIGHT: 4, cv2.CAP_PROP_FRAME_WIDTH: 6}.get(prop, 0)

    def set(self, prop, value):
        self.thread_ids.add(threading.get_ident())
        return prop in (cv2.CAP_PROP_EXPOSURE, cv2.CAP_PROP_AUTO_EXPOSURE)

    def grab(self):
        return True

    def read(self):
        self.thread_ids.add(threading.get_ident())
        i = self.reads
        self.reads += 1
        time.sleep(self.delays[i])
        return True, np.full((4, 6), i, np.uint8)

    def getBackendName(self):
        return "V4L2"

    def release(self):
        pass


def test_time_out_and_the_late_frame_is_dropped_as_stale():
    fake = _SlowCapture([0.0, 0.6, 0.0])
    with OpenCVCamera(0, capture_factory=lambda src, api: fake, exposure_s=0.004) as cam:
        assert cam.applied["exposure_s"] is True
        assert cam.capture(timeout_s=1).image[0, 0, 0] == 0
        t0 = time.monotonic()
        with pytest.raises(CaptureTimeout, match="longer than 0.2 s"):
            cam.capture(timeout_s=0.2)
        assert time.monotonic() - t0 < 0.5
        # Frame 1 arrived after its deadline: never returned; the next capture is frame 2.
        assert cam.capture(timeout_s=2).image[0, 0, 0] == 2
    assert len(fake.thread_ids) == 1 and threading.get_ident() not in fake.thread_ids


def test_bad_sources(tmp_path):
    with pytest.raises(SacError, match="does not exist"):
        OpenCVCamera(tmp_path / "missing.avi").open()
    (tmp_path / "junk.avi").write_bytes(b"\0" * 1000)
    with pytest.raises(SacError, match="could not be opened"):
        OpenCVCamera(tmp_path / "junk.avi").open()
    src = _sequence(tmp_path, [np.zeros((8, 10), np.uint8)])
    with pytest.raises(SacError, match=r"10x8 \(cols x rows\), expected frame_shape \(1, 8, 8\)"):
        OpenCVCamera(src, frame_shape=(1, 8, 8)).open()
    with pytest.raises(SacError, match="dtype"):
        OpenCVCamera(0, dtype="float32")

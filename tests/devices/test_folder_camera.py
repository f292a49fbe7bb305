"""Folder camera: new files only, complete files only, oldest first, RAW decoded linearly."""

import shutil
import threading
import time

import cv2
import numpy as np
import pytest

from engine.devices.folder_camera import FolderCamera
from engine.base.ports import Camera, CaptureTimeout, DeviceError
from engine.devices.raw_linear import decode_raw_linear
from engine.errors import SacError

KODAK = "raw-kodak-dc50/RAW_KODAK_DC50.KDC"


def _write_later(path, data: bytes, *, delay_s=0.05, chunks=1, chunk_pause_s=0.0):
    """Write ``data`` to ``path`` from a thread, like tethering software does."""
    def run():
        time.sleep(delay_s)
        step = -(-len(data) // chunks)
        with open(path, "wb") as f:
            for i in range(0, len(data), step):
                f.write(data[i:i + step])
                f.flush()
                time.sleep(chunk_pause_s)
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_png_frames_are_returned_as_stored_with_their_path(tmp_path):
    rng = np.random.default_rng(3)
    frame = rng.integers(0, 65536, (40, 56), dtype=np.uint16)
    cv2.imwrite(str(tmp_path / "old.png"), frame // 2)  # there before open: not a new exposure
    cam = FolderCamera(tmp_path, stable_s=0.05, frame_shape=(1, 40, 56))
    assert isinstance(cam, Camera)
    with cam:
        cv2.imwrite(str(tmp_path / "shot_0001.png"), frame)
        got = cam.capture(timeout_s=3)
    assert got.image.shape == (1, 40, 56) and got.image.dtype == np.uint16
    np.testing.assert_array_equal(got.image[0], frame)
    assert got.source_path == str(tmp_path / "shot_0001.png")


def test_raw_file_written_slowly_is_read_only_once_complete(shared_data, tmp_path):
    data = (shared_data / KODAK).read_bytes()
    expected = decode_raw_linear(shared_data / KODAK, mode="green")
    with FolderCamera(tmp_path, stable_s=0.3, poll_s=0.02) as cam:
        # Eight pieces 0.1 s apart: the file sits half-written for 0.7 s, longer than a poll.
        writer = _write_later(tmp_path / "IMG_0001.KDC", data, chunks=8, chunk_pause_s=0.1)
        got = cam.capture(timeout_s=10)
        writer.join()
    assert got.image.dtype == np.float32 and got.image.shape == (1, *expected.shape)
    np.testing.assert_array_equal(got.image[0], expected)
    assert got.meta["white_level"] == 16383 and got.meta["file_size"] == len(data)


def test_files_are_delivered_oldest_first_and_once(tmp_path):
    frames = [np.full((8, 8), v, np.uint8) for v in (10, 20, 30)]
    with FolderCamera(tmp_path, stable_s=0.05) as cam:
        for i, name in enumerate(["c.png", "a.png", "b.png"]):  # written in this order
            cv2.imwrite(str(tmp_path / name), frames[i])
            time.sleep(0.02)
        got = [int(cam.capture(timeout_s=3).image[0, 0, 0]) for _ in range(3)]
        assert got == [10, 20, 30]
        with pytest.raises(CaptureTimeout):
            cam.capture(timeout_s=0.2)


def test_time_out_when_no_file_arrives(tmp_path):
    with FolderCamera(tmp_path, stable_s=0.05) as cam:
        (tmp_path / "partial.dng.part").write_bytes(b"x")  # still being downloaded: ignored
        (tmp_path / "notes.txt").write_bytes(b"x")  # not an image
        t0 = time.monotonic()
        with pytest.raises(CaptureTimeout, match=r"no new file.*unsupported type \.txt"):
            cam.capture(timeout_s=0.3)
        assert 0.3 <= time.monotonic() - t0 < 2.0


def test_jpeg_frames_are_accepted_with_one_warning_that_they_are_not_linear(tmp_path):
    told = []
    ramp = np.tile(np.arange(0, 256, 4, dtype=np.uint8), (64, 1))
    with FolderCamera(tmp_path, stable_s=0.05, warn=told.append) as cam:
        for name in ("a.jpg", "b.jpeg"):
            cv2.imwrite(str(tmp_path / name), ramp, [cv2.IMWRITE_JPEG_QUALITY, 95])
            time.sleep(0.02)
        first, second = cam.capture(timeout_s=3), cam.capture(timeout_s=3)
    assert first.image.shape == (1, 64, 64) and first.image.dtype == np.uint8
    assert np.abs(first.image[0].astype(int) - ramp).max() <= 4  # JPEG at quality 95
    assert first.meta["linear"] is False and second.meta["linear"] is False
    assert len(told) == 1 and "a.jpg is JPEG" in told[0] and "not linear" in told[0]
    assert "calibrat" in told[0]


def test_a_file_rewritten_under_the_same_name_is_a_new_frame(tmp_path):
    with FolderCamera(tmp_path, stable_s=0.05) as cam:
        cv2.imwrite(str(tmp_path / "capture.png"), np.full((4, 4), 1, np.uint8))
        assert cam.capture(timeout_s=3).image[0, 0, 0] == 1
        with pytest.raises(CaptureTimeout):  # unchanged: not delivered twice
            cam.capture(timeout_s=0.2)
        time.sleep(0.01)
        cv2.imwrite(str(tmp_path / "capture.png"), np.full((4, 4), 2, np.uint8))
        assert cam.capture(timeout_s=3).image[0, 0, 0] == 2


def test_wrong_frame_shape_and_bad_setup(tmp_path, shared_data):
    with FolderCamera(tmp_path, stable_s=0.05, frame_shape=(1, 10, 10)) as cam:
        cv2.imwrite(str(tmp_path / "x.png"), np.zeros((12, 10), np.uint8))
        with pytest.raises(DeviceError, match=r"shape \(1, 12, 10\), expected \(1, 10, 10\)"):
            cam.capture(timeout_s=3)
    with pytest.raises(SacError, match="does not exist"):
        FolderCamera(tmp_path / "missing").open()
    with pytest.raises(SacError, match="mode="):
        FolderCamera(tmp_path, mode="grey")
    nef = shared_data / "raw-nikon-coolscan-nef/Nikon_uncompressed.nef"
    with FolderCamera(tmp_path, stable_s=0.05) as cam:
        shutil.copy(nef, tmp_path / "scan.nef")
        with pytest.raises(SacError, match="not a Bayer mosaic"):
            cam.capture(timeout_s=3)


def test_demosaic_mode_gives_rgb(tmp_path, shared_data):
    with FolderCamera(tmp_path, mode="demosaic", stable_s=0.05) as cam:
        shutil.copy(shared_data / KODAK, tmp_path / "a.kdc")
        raw = cam.capture(timeout_s=5)
        bgr = np.zeros((6, 6, 3), np.uint8)
        bgr[..., 0] = 200  # blue in OpenCV's order
        cv2.imwrite(str(tmp_path / "b.png"), bgr)
        png = cam.capture(timeout_s=5)
    assert raw.image.shape == (1, 512, 768, 3) and raw.image.dtype == np.float32
    assert png.image.shape == (1, 6, 6, 3) and png.image[0, 0, 0].tolist() == [0, 0, 200]

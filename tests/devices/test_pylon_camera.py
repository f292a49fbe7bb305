"""The pylon adapter on pylon's own camera emulation (``PYLON_CAMEMU``; pypylon ships it)."""

import os
import sys

import cv2
import numpy as np
import pytest

os.environ.setdefault("PYLON_CAMEMU", "2")  # before pypylon is first imported
pytest.importorskip("pypylon", reason="pypylon not installed (pip install 'sac-confocal[pylon]')")

from engine.devices.controls import CameraControls, apply_controls  # noqa: E402
from engine.base.ports import Camera, DeviceError  # noqa: E402
from engine.devices.pylon_camera import PylonCamera, available_cameras  # noqa: E402
from engine.errors import SacError  # noqa: E402


def _serve_file(cam: PylonCamera, path) -> None:
    """Point the emulator at an image file (only while not grabbing)."""
    node = cam._cam
    cam._while_stopped(lambda: (setattr(node.TestImageSelector, "Value", "Off"),
                                setattr(node.ImageFileMode, "Value", "On"),
                                setattr(node.ImageFilename, "Value", str(path))))


def test_emulated_cameras_are_listed_by_serial_and_an_unknown_serial_names_them():
    serials = [c["serial"] for c in available_cameras()]
    assert len(serials) >= 1 and all(c["model"] == "Emulation" for c in available_cameras())
    with pytest.raises(SacError, match=rf"not found; available: {serials[0]} \(Emulation\)"):
        PylonCamera("4711-0000").open()


def test_exposure_and_gain_are_set_and_read_back_and_out_of_range_names_the_range():
    with PylonCamera(exposure_s=0.0025, gain=6.0) as cam:
        assert isinstance(cam, Camera) and isinstance(cam, CameraControls)
        # the device holds whole microseconds: read back exact to 1 us by construction
        assert cam.exposure_s == pytest.approx(0.0025, abs=1e-6)
        assert cam._exposure_node().Value == pytest.approx(2500.0, abs=1.0)  # the device's µs
        assert cam.gain == pytest.approx(6.0, abs=1e-3)
        ranges = cam.control_ranges()
        assert ranges.gain_unit == "dB" and "software" in ranges.triggers
        with pytest.raises(SacError, match=r"exposure_s=20 s is outside the camera's range "
                                           r"1e-06\.\.10 s"):
            cam.set_exposure_s(20.0)
        with pytest.raises(SacError, match=r"gain=99 is outside the camera's range 0\.\.48"):
            apply_controls(cam, {"gain": 99})
        # whole microseconds by construction, as above
        assert cam.exposure_s == pytest.approx(0.0025, abs=1e-6)  # nothing changed


def test_mono12_frames_arrive_as_16_bit_with_12_bits_recorded(tmp_path):
    scene = (np.arange(240 * 320).reshape(240, 320) % 256).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "scene.png"), scene)
    with PylonCamera(pixel_format="Mono12", frame_shape=(1, 240, 320)) as cam:
        _serve_file(cam, tmp_path / "scene.png")
        got = cam.capture(timeout_s=5)
    assert got.image.shape == (1, 240, 320) and got.image.dtype == np.uint16
    assert got.meta["bit_depth"] == 12 and got.meta["pixel_format"] == "Mono12"
    # the emulator widens an 8-bit file to 12 bits by 16: every code is the file's times 16
    np.testing.assert_array_equal(got.image[0], scene.astype(np.uint16) * 16)
    # 12-bit codes by construction (the emulator's widening by 16)
    assert int(got.image.max()) <= 4095


def test_software_trigger_gives_exactly_one_new_frame_per_capture(tmp_path):
    with PylonCamera(pixel_format="Mono8", trigger="software") as cam:
        ids = [cam.capture(timeout_s=5).meta for _ in range(5)]
    assert [m["block_id"] for m in ids] == list(range(ids[0]["block_id"], ids[0]["block_id"] + 5))
    assert all(m["skipped_frames"] == 0 and m["trigger"] == "software" for m in ids)


def test_bayer_frames_go_through_the_linear_green_sites(tmp_path):
    rng = np.random.default_rng(3)
    mosaic = rng.integers(0, 256, (120, 160), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "mosaic.png"), mosaic)
    with PylonCamera(pixel_format="BayerRG8", frame_shape=(1, 60, 80)) as cam:
        _serve_file(cam, tmp_path / "mosaic.png")
        got = cam.capture(timeout_s=5).image
        cam.bayer_mode = "demosaic"
        cam.frame_shape = (1, 120, 160, 3)
        rgb = cam.capture(timeout_s=5).image
    # RGGB: the green sites are (0, 1) and (1, 0) of each cell
    green = (mosaic[0::2, 1::2].astype(float) + mosaic[1::2, 0::2]) / 2
    # integer camera codes: the emulator's rounding, at most half a code by construction
    assert got.shape == (1, 60, 80) and np.abs(got[0] - green).max() <= 0.5 + 1e-9
    # OpenCV's demosaic keeps the red sites' own values (its one-pixel border aside)
    np.testing.assert_array_equal(rgb[0, 2:-2:2, 2:-2:2, 0], mosaic[2:-2:2, 2:-2:2])


def test_a_closed_camera_is_a_device_error_not_a_hang():
    cam = PylonCamera()
    cam.open()
    cam.capture(timeout_s=5)
    cam._cam.StopGrabbing()
    cam._cam.Close()
    with pytest.raises(DeviceError, match="was closed"):
        cam.capture(timeout_s=1)
    cam.close()


def test_without_pypylon_the_message_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pypylon", None)
    with pytest.raises(SacError, match=r"pip install 'sac-confocal\[pylon\]'"):
        PylonCamera().open()

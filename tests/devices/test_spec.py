import numpy as np
import pytest

from engine.base.frames import FrameFormat
from engine.devices.spec import camera_from_spec, projector_from_spec
from engine.errors import SacError

PROJ = FrameFormat(count=1, shape_rc=(768, 1024), dtype="uint8")
CAM = FrameFormat(count=1, shape_rc=(480, 640), dtype="uint16")


def test_specs_build_the_named_adapters_with_the_rig_formats(tmp_path):
    null = projector_from_spec("null", frame_format=PROJ)
    assert null.frame_shape == (1, 768, 1024) and null.frame_dtype == np.uint8
    full = projector_from_spec("fullscreen:HDMI-1", frame_format=PROJ)
    assert full.screen_name == "HDMI-1" and full.frame_shape == (1, 768, 1024)
    cam = camera_from_spec("opencv:frames/%04d.png", frame_format=CAM, exposure_s=0.01)
    assert cam.source == "frames/%04d.png" and cam.frame_shape == (1, 480, 640)
    assert cam.dtype == np.uint16 and cam.exposure_s == 0.01
    assert camera_from_spec("opencv:2").source == 2
    folder = camera_from_spec(f"folder:{tmp_path}", raw_mode="demosaic")
    assert folder.folder == tmp_path and folder.mode == "demosaic"


def test_bad_specs_name_the_kinds():
    with pytest.raises(SacError, match="expected one of null, fullscreen:SCREEN_NAME"):
        projector_from_spec("hdmi", frame_format=PROJ)
    with pytest.raises(SacError, match="fullscreen:SCREEN_NAME"):
        projector_from_spec("fullscreen:", frame_format=PROJ)
    with pytest.raises(SacError, match="opencv:SOURCE, folder:PATH, pylon:SERIAL"):
        camera_from_spec("gphoto2:auto")
    with pytest.raises(SacError, match="2 physical cameras"):
        camera_from_spec("opencv:0", frame_format=FrameFormat(2, (4, 4), "uint8"))

"""One device registry: command-line specs and bench files parse into the same adapter and
settings and build the same port (they were two factories: devices/spec.py, bench/devices.py)."""

import pytest

from engine.base.frames import FrameFormat
from engine.bench.schema import CAMERA_ADAPTERS, PROJECTOR_ADAPTERS, bench_from_specs
from engine.devices.registry import adapters, parse_spec
from engine.devices.spec import camera_from_spec, projector_from_spec
from engine.errors import SacError

CAM = FrameFormat(1, (48, 64), "uint16", white_level=4095)
PROJ = FrameFormat(1, (32, 40), "uint8")


def test_bench_files_know_exactly_the_registrys_adapters():
    assert PROJECTOR_ADAPTERS == tuple(a.name for a in adapters("projector"))
    assert CAMERA_ADAPTERS == tuple(a.name for a in adapters("camera"))


@pytest.mark.parametrize("spec, role, expected", [
    ("null", "projector", ("null", {})),
    ("fullscreen:HDMI-1", "projector", ("fullscreen", {"screen": "HDMI-1"})),
    ("opencv:frames/%04d.png", "camera", ("opencv", {"source": "frames/%04d.png"})),
    ("folder:/tmp/x", "camera", ("folder", {"path": "/tmp/x"})),
    ("pylon:", "camera", ("pylon", {"device": ""})),
])
def test_a_spec_and_a_bench_entry_are_one_adapter_with_one_setting(spec, role, expected):
    assert parse_spec(spec, role) == expected
    bench = bench_from_specs(rig="demo", calibration=None,
                             projector=spec if role == "projector" else "null",
                             camera=spec if role == "camera" else "opencv:0")
    entry = bench.projector if role == "projector" else bench.camera
    assert (entry.adapter, entry.settings) == expected


def test_the_cli_and_a_bench_file_build_the_same_camera(tmp_path):
    from engine.bench.devices import BenchFormats, bench_devices

    spec = bench_from_specs(rig="demo", calibration=None, projector="null",
                            camera=f"folder:{tmp_path}")
    projector, camera = bench_devices(spec, BenchFormats(PROJ, CAM, {}))
    direct = camera_from_spec(f"folder:{tmp_path}", frame_format=CAM)
    assert type(camera.inner) is type(direct) and camera.inner.folder == direct.folder
    assert camera.inner.frame_shape == direct.frame_shape == (1, 48, 64)
    assert projector.frame_shape == projector_from_spec("null", frame_format=PROJ).frame_shape


def test_a_spec_without_its_argument_names_the_form():
    with pytest.raises(SacError, match="expected folder:PATH"):
        bench_from_specs(rig="demo", calibration=None, projector="null", camera="folder:")

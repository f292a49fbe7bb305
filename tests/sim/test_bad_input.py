"""Malformed rigs, scenes and frames: one line naming the field, exit code 2, no traceback."""

import json
import subprocess
import sys

import numpy as np
import pytest

from engine.errors import SacError
from engine.rigs.schema import load_rig, load_rig_document, rig_from_dict
from engine.sim.scene import build_scene, load_scene_document


def _rig(**changes):
    doc = load_rig_document("demo")
    for path, value in changes.items():
        node = doc
        keys = path.split("__")
        for key in keys[:-1]:
            node = node[key]
        if value is None:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return doc


@pytest.mark.parametrize("changes, fragment", [
    ({"projector__size_rc": [576]}, "projector.size_rc"),
    ({"projector__fov_deg": "wide"}, "projector.fov_deg"),
    ({"camera__bit_depth": 40}, "camera.bit_depth"),
    ({"mirror_array": None}, "mirror_array"),
    ({"kind": "hologram"}, "kind"),
    ({"schema_version": 9}, "schema_version"),
    ({"projector__colour": True}, "projector.colour"),
])
def test_malformed_rig_names_the_field(changes, fragment):
    with pytest.raises(SacError, match=fragment.replace(".", r"\.")):
        rig_from_dict(_rig(**changes))


def test_malformed_scene_names_the_field(demo_rig_geometry):
    doc = load_scene_document("plant")
    doc["objects"][1]["size_mm"] = [10]
    with pytest.raises(SacError, match=r"objects\[1\]\.size_mm"):
        build_scene(doc, demo_rig_geometry.reference, texel_mm=0.3)
    doc = load_scene_document("plant")
    doc["objects"][1]["texture"]["kind"] = "marble"
    with pytest.raises(SacError, match="marble"):
        build_scene(doc, demo_rig_geometry.reference, texel_mm=0.3)


def test_wrong_projector_frame_names_shape_and_dtype(ideal_screen_renderer):
    with pytest.raises(SacError, match=r"shape \(1, 100, 100\), expected \(1, 576, 576\)"):
        ideal_screen_renderer.render(np.zeros((1, 100, 100), np.uint8))
    with pytest.raises(SacError, match="dtype float64, expected uint8"):
        ideal_screen_renderer.render(np.zeros((1, 576, 576)))


def _sac(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_reports_bad_input_in_one_line_with_exit_code_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_rig(camera__exposure_s=-1)))
    for args, fragment in [(["simulate", "--rig", "nowhere", "--out", str(tmp_path)], "unknown rig 'nowhere'"),
                           (["simulate", "--rig", str(bad), "--out", str(tmp_path)], "camera.exposure_s"),
                           (["simulate", "--scene", "nope", "--out", str(tmp_path)], "unknown scene 'nope'"),
                           (["simulate", "--projector-frame", str(tmp_path / "none.png"), "--out", str(tmp_path)],
                            "not found")]:
        result = _sac(*args)
        assert result.returncode == 2, result.stderr
        assert fragment in result.stderr
        assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_cli_simulate_writes_a_16_bit_tiff_and_preview(tmp_path):
    import cv2
    result = _sac("simulate", "--rig", "demo", "--scene", "screen", "--projector-frame", "flood", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    tif = cv2.imread(str(tmp_path / "camera.tif"), cv2.IMREAD_UNCHANGED)
    assert tif.dtype == np.uint16 and tif.shape == (1152, 1152)
    assert (tmp_path / "camera.png").is_file()
    assert load_rig("demo").camera.black_level_dn - 20 < np.median(tif[:30, :30]) < 100  # the dark border

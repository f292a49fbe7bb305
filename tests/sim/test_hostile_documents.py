"""Issue 13, items 1-4: every class of bad rig, scene and calibration found from outside,
each refused in one line that names the field (and the file), before anything is allocated."""

import copy
import json

import pytest

from engine.calib.io import load_calibration
from engine.errors import SacError
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig, load_rig_document, rig_from_dict
from engine.sim.load import texel_mm_for
from engine.sim.scene import build_scene, load_scene_document
from engine.sim.truth import calibration_from_truth

DEMO = load_rig_document("demo")


def _set(doc, path, value):
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


@pytest.mark.parametrize("path,value,message", [
    (("projector", "power"), float("inf"), "field 'projector.power' must be a finite number"),
    (("mirror_array", "focal_distance_mm"), float("inf"), "'mirror_array.focal_distance_mm' must be a finite"),
    (("mirror_array", "return_angle_deg"), float("nan"), "'mirror_array.return_angle_deg' must be a finite"),
    (("camera", "exposure_s"), float("inf"), "'camera.exposure_s' must be a finite"),
    (("projector", "defocus_px_per_mm"), 1e308, r"'projector.defocus_px_per_mm' must be within \[0, 10\]"),
    (("camera", "size_rc"), [10**6, 10**6], r"'camera.size_rc' must hold values within \[None, 16384\]"),
    (("reference", "shape_rc"), [100000, 100000], r"'reference.shape_rc' must hold values within"),
    (("projector", "size_rc"), [100000, 100000], "'projector.size_rc'"),  # was blamed on frame_id
    (("camera", "size_rc"), [16384, 16384], r"camera.size_rc 16384x16384 px has 268 Mpx"),
])
def test_rig_numbers(path, value, message):
    with pytest.raises(SacError, match=message) as err:
        build_rig(rig_from_dict(_set(DEMO, path, value), origin="r.json"))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("raw,message", [
    (b'{"schema": "sac-rig", "name": "\xe9t\xe9"}', r"rig file .*bad.json.*: not UTF-8 text"),
    (b'{"a":' * 100000 + b"1" + b"}" * 100000, "nested deeper than 32 levels"),
    (json.dumps(DEMO).replace('"power": 0.0625', '"power": Infinity').encode(), "Infinity is not allowed"),
])
def test_rig_files(tmp_path, raw, message):
    (tmp_path / "bad.json").write_bytes(raw)
    with pytest.raises(SacError, match=message):
        load_rig(tmp_path / "bad.json")


SCENE = load_scene_document("soldier")
RIG = build_rig(rig_from_dict(DEMO))


@pytest.mark.parametrize("key,value,message", [
    ("center_mm", [float("nan"), 0, 0], r"field 'objects\[0\].center_mm' must hold finite numbers"),
    ("radius_mm", float("inf"), "radius_mm' must be a finite number"),
    ("radius_mm", 1e6, r"radius_mm' must be within \(0, 5000\]"),
    ("radius_mm", -1.0, r"radius_mm' must be > 0"),  # a radius is positive
    ("texture", {"kind": "constant", "albedo": "red"}, r"'objects\[0\].texture.albedo' must be a number"),
    ("texture", {"kind": ["leaves"]}, "texture kind .* is not known"),
])
def test_scene_values(key, value, message):
    doc = copy.deepcopy(SCENE)
    obj = doc["objects"][0]
    if key == "radius_mm":
        obj.update(type="sphere", radius_mm=value)
        obj.pop("size_mm", None)
        obj.pop("tilt_deg", None)
    else:
        obj[key] = value
    with pytest.raises(SacError, match=message):
        build_scene(doc, RIG.reference, texel_mm=texel_mm_for(RIG))


def test_a_large_object_is_refused_with_the_texel_count():
    doc = copy.deepcopy(SCENE)
    doc["objects"][0].update(type="sphere", radius_mm=4000.0)
    doc["objects"][0].pop("size_mm", None)
    with pytest.raises(SacError, match=r"needs \d+ M texels \(at most 16 M\)"):
        build_scene(doc, RIG.reference, texel_mm=texel_mm_for(RIG))


def test_non_utf8_scene_file(tmp_path):
    (tmp_path / "s.json").write_bytes(b'{"name": "\xff"}')
    with pytest.raises(SacError, match="scene file .* not UTF-8"):
        load_scene_document(tmp_path / "s.json")


CAL = calibration_from_truth(RIG).to_dict()


@pytest.mark.parametrize("change,message", [
    (lambda c: c.update(ref_shape_rc=[10**9, 10**9]), r"'ref_shape_rc' must hold values within"),
    (lambda c: c.update(focal_distance_mm=1e400), "Infinity is not allowed"),
    (lambda c: c["projectors"][0].update(physical_index="0"), r"'projectors\[0\].physical_index' must be an integer"),
    (lambda c: c["camera_format"].update(count="x"), "'camera_format.count' must be an integer"),
])
def test_calibration_files(tmp_path, change, message):
    data = copy.deepcopy(CAL)
    change(data)
    (tmp_path / "c.json").write_text(json.dumps(data))
    with pytest.raises(SacError, match=message) as err:
        load_calibration(tmp_path / "c.json")
    assert "c.json" in str(err.value)  # the file is named


def test_patterns_shape_checked_before_allocating(capsys):
    from engine.cli.main import main

    assert main(["patterns", "--family", "sinuous", "--shape", "100000x100000"]) == 2
    assert "--shape 100000x100000 px must have sides within [1, 16384] px" in capsys.readouterr().err

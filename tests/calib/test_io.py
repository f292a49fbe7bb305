"""The calibration file: round trip, atomic writes, refusals."""

import json
import os

import numpy as np
import pytest

import engine.calib.io as calib_io
from engine.storage import atomic
from engine.calib.io import load_calibration, save_calibration
from engine.calib.radiometric import gamma_response
from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError


def _calibration(rig="demo"):
    mirrored = np.array([[-1.2, 0.01, 700.0], [0.02, 1.1, 30.0], [1e-5, -2e-5, 1.0]])
    plain = np.array([[1.1, 0.0, 40.0], [0.0, 1.1, 20.0], [0.0, 0.0, 1.0]])
    projectors = (VirtualDevice("p0", 0, (0, 0, 380, 500), plain, np.array([10.0, 20.0])),
                  VirtualDevice("p1", 0, (0, 510, 380, 500), mirrored, np.array([-30.0, 5.5])))
    cameras = (VirtualDevice("c0", 0, (10, 10, 400, 600), mirrored, np.array([10.0, 20.0]), 0),)
    return Calibration(rig, (300, 400), 0.25, 800.0, projectors, cameras,
                       FrameFormat(1, (768, 1024), "uint8"), FrameFormat(1, (1024, 1280), "uint16"),
                       errors={"p0": {"mean_px": 0.12}},
                       radiometry={"camera": gamma_response(2.2, max_code=65535, knots=64).to_json(),
                                   "projector": [gamma_response(2.2).to_json()]},
                       frame_id={"projector_rc": [700, 0, 60, 120], "camera_rc": [900, 0, 80, 160],
                                 "bits": 8})


def test_round_trip_keeps_everything(tmp_path):
    calib = _calibration()
    path = save_calibration(tmp_path / "calib.json", calib)
    back = load_calibration(path, rig_name="demo")
    assert back.rig_name == "demo" and back.errors == calib.errors and back.frame_id == calib.frame_id
    for a, b in zip(back.projectors + back.cameras, calib.projectors + calib.cameras):
        np.testing.assert_array_equal(a.frame_from_ref, b.frame_from_ref)  # exact: JSON floats
        assert a.region_rc == b.region_rc and a.coaxial_with == b.coaxial_with
    assert back.radiometry == calib.radiometry
    assert back.parallax_shift_px(back.projectors[1], 100.0).tolist() == \
        calib.parallax_shift_px(calib.projectors[1], 100.0).tolist()
    assert json.loads(path.read_text())["schema_version"] == 1  # plain JSON, no pickle


def test_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "calib.json"
    save_calibration(path, _calibration())
    before = path.read_bytes()

    def crash(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", crash)
    with pytest.raises(SacError, match="cannot write calibration file .*disk full"):
        save_calibration(path, _calibration(rig="other"))
    assert path.read_bytes() == before  # the old file is intact
    assert sorted(os.listdir(tmp_path)) == ["calib.json"]  # and no temporary file is left


def test_file_mode_follows_the_umask(tmp_path):
    # mkstemp's 0600 hid a calibration from the rest of the lab (issue 16)
    old = os.umask(0o022)
    try:
        path = save_calibration(tmp_path / "calib.json", _calibration())
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


def test_other_rig_refused(tmp_path):
    path = save_calibration(tmp_path / "c.json", _calibration("paper"))
    with pytest.raises(SacError, match="this calibration is for rig 'paper', not 'demo'"):
        load_calibration(path, rig_name="demo")


@pytest.mark.parametrize("version,message", [(2, "newer than this sac"),
                                             (0, "older than 1 and cannot be migrated"),
                                             ("1", "must be an integer")])
def test_schema_versions(tmp_path, version, message):
    data = _calibration().to_dict()
    data["schema_version"] = version
    path = tmp_path / "c.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SacError, match=message):
        load_calibration(path)


def test_registered_migration_is_applied(tmp_path, monkeypatch):
    data = _calibration().to_dict()
    data["schema_version"] = 0
    data["focal_distance"] = data.pop("focal_distance_mm")  # a made-up older field name

    def upgrade(old):
        old["focal_distance_mm"] = old.pop("focal_distance")
        old["schema_version"] = 1
        return old

    monkeypatch.setitem(calib_io.MIGRATIONS, 0, upgrade)
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    assert load_calibration(path).focal_distance_mm == 800.0


def test_bad_files_refused(tmp_path):
    with pytest.raises(SacError, match="calibration file not found"):
        load_calibration(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{\"schema\": ")
    with pytest.raises(SacError, match="not valid JSON"):
        load_calibration(bad)
    bad.write_text(json.dumps({"hello": 1}))
    with pytest.raises(SacError, match="not a sac calibration file"):
        load_calibration(bad)
    data = _calibration().to_dict()
    data["cameras"][0]["region_rc"] = [900, 0, 200, 100]  # leaves the 1024-row frame
    bad.write_text(json.dumps(data))
    with pytest.raises(SacError, match="camera 'c0' region_rc .* is not inside"):
        load_calibration(bad)
    data = _calibration().to_dict()
    data["projectors"][0]["frame_from_ref"] = [[1, 2, 3], [2, 4, 6], [0, 0, 1]]
    bad.write_text(json.dumps(data))
    with pytest.raises(SacError, match="projector 'p0' frame_from_ref is singular"):
        load_calibration(bad)
    del data["ref_px_mm"]
    bad.write_text(json.dumps(data))
    with pytest.raises(SacError, match="field 'ref_px_mm' is missing"):
        load_calibration(bad)


def test_non_finite_not_saved(tmp_path):
    calib = _calibration().with_errors(p0={"mean_px": float("nan")})
    with pytest.raises(SacError, match="non-finite"):
        save_calibration(tmp_path / "c.json", calib)
    assert not (tmp_path / "c.json").exists()

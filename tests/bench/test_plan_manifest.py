"""A calibration plan's manifest and captures from the operator's disk: every hostile edit is
one line naming the field, every path outside the plan folder refused (issue 21, 1 and 10),
and ``sac plan --calibration`` refuses bad depths before it writes anything (21.6)."""

import copy
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from engine.bench.plan_manifest import capture_path, check_calibration_plan, read_calibration_plan
from engine.errors import SacError
from engine.rigs.schema import load_rig_document


def small_manifest() -> dict:
    """A manifest of the shape ``write_calibration_plan`` writes, two groups of two frames."""
    frame = lambda k: {"name": f"{k:06d}", "frame_id": 1_000_001 + k, "crc32": 12345 + k,
                       "exposure_factor": 1.0}
    return {"schema": "sac-calibration-plan", "schema_version": 1, "rig": "demo",
            "rig_document": copy.deepcopy(load_rig_document("demo")),  # a cached document
            "options": {"depths_mm": [40.0], "board_square_mm": 5.0, "radiometry": True},
            "camera": {"base_exposure_s": 0.05, "format": [1, 1152, 1152], "dtype": "uint16"},
            "save_captures_as": "frames/<name>.tiff", "frames": 4,
            "groups": [{"surface": "screen", "depth_mm": 0.0, "instruction": "Place the screen.",
                        "frames": [frame(0), frame(1)]},
                       {"surface": "board", "depth_mm": 40.0, "instruction": "Place the board.",
                        "frames": [frame(2), frame(3)]}]}


def _set(doc, path, value):
    *parents, key = path
    for p in parents:
        doc = doc[p]
    if value is KeyError:
        del doc[key]
    else:
        doc[key] = value


HOSTILE = [  # (path, value, what the message names); the first seven are issue 21's
    (("groups",), "abc", "groups"), (("groups",), KeyError, "groups"),
    (("frames",), KeyError, "frames"), (("camera",), KeyError, "camera"),
    (("options",), KeyError, "options"), (("camera", "base_exposure_s"), "abc", "base_exposure_s"),
    (("groups", 0, "frames"), "x", "groups[0].frames"),
    (("groups", 0, "frames", 0, "name"), "/etc/passwd", "name"),
    (("groups", 0, "frames", 0, "name"), "../../x", "name"),
    (("groups", 0, "frames", 0, "name"), 7, "name"),
    (("groups", 0, "frames", 0, "crc32"), -1, "crc32"),
    (("groups", 0, "frames", 0, "crc32"), 2**40, "crc32"),
    (("groups", 0, "frames", 0, "frame_id"), 1.5, "frame_id"),
    (("groups", 0, "frames", 0, "exposure_factor"), 0, "exposure_factor"),
    (("groups", 0, "frames", 0, "exposure_factor"), 1e300, "exposure_factor"),
    (("groups", 0, "surface"), "wall", "surface"), (("groups", 0, "depth_mm"), 1e9, "depth_mm"),
    (("groups", 0, "depth_mm"), -5, "depth_mm"), (("groups", 0, "instruction"), None, "instruction"),
    (("groups", 0, "zz"), 1, "zz"), (("zz",), 1, "zz"), (("groups",), [], "groups"),
    (("frames",), 5, "frames"), (("frames",), 10**9, "frames"),
    (("camera", "format"), [1, 100000, 100000], "camera.format"),
    (("camera", "format"), "1152", "camera.format"), (("camera", "dtype"), "int64", "dtype"),
    (("camera", "base_exposure_s"), 1e9, "base_exposure_s"),
    (("options", "depths_mm"), [0.0], "depths_mm"), (("options", "depths_mm"), "40", "depths_mm"),
    (("options", "depths_mm"), list(range(1, 200)), "depths_mm"),
    (("options", "board_square_mm"), -1, "board_square_mm"),
    (("options", "radiometry"), "yes", "radiometry"), (("rig",), None, "rig"),
    (("rig_document",), [], "rig_document"),
]


@pytest.mark.parametrize("path,value,names", HOSTILE, ids=[".".join(map(str, h[0])) + "=" + repr(h[1])[:12]
                                                           for h in HOSTILE])
def test_hostile_manifest_fields_are_one_line_naming_the_field(path, value, names):
    doc = small_manifest()
    _set(doc, path, value)
    with pytest.raises(SacError) as info:
        check_calibration_plan(doc, source="calibration plan 'p/manifest.json'")
    message = str(info.value)
    assert message.startswith("calibration plan 'p/manifest.json': ") and "\n" not in message
    assert names in message, message


def test_a_valid_manifest_passes_and_a_duplicate_name_is_refused():
    doc = small_manifest()
    assert check_calibration_plan(copy.deepcopy(doc), source="p")["frames"] == 4
    doc["groups"][1]["frames"][0]["name"] = "000000"
    with pytest.raises(SacError, match="appears twice"):
        check_calibration_plan(doc, source="p")


def _plan_folder(tmp_path):
    folder = tmp_path / "plan"
    (folder / "frames").mkdir(parents=True)
    (folder / "manifest.json").write_text(json.dumps(small_manifest()))
    return folder


def test_paths_out_of_the_plan_folder_are_refused(tmp_path):
    """A symlinked manifest, frames folder or capture was read; the session reader refuses
    the same."""
    folder = _plan_folder(tmp_path)
    assert read_calibration_plan(folder)["frames"] == 4
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "000000.tiff").write_bytes(b"II*\x00")
    (folder / "frames" / "000000.tiff").symlink_to(outside / "000000.tiff")
    with pytest.raises(SacError, match="capture of frame 000000: path 'frames/000000.tiff' "
                                       "points outside the plan folder"):
        capture_path(folder, "000000")
    os.mkfifo(folder / "frames" / "000001.tiff")
    with pytest.raises(SacError, match="000001.tiff' is not a regular file"):
        capture_path(folder, "000001")
    assert capture_path(folder, "000002") is None

    os.rename(folder / "frames", tmp_path / "frames-real")
    (folder / "frames").symlink_to(tmp_path / "frames-real")
    with pytest.raises(SacError, match="path 'frames' points outside the plan folder"):
        capture_path(folder, "000002")

    os.rename(folder / "manifest.json", outside / "manifest.json")
    (folder / "manifest.json").symlink_to(outside / "manifest.json")
    with pytest.raises(SacError, match="path 'manifest.json' points outside the plan folder"):
        read_calibration_plan(folder)


def sac(*args, cwd):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("depths", ["nan", "0", "", "inf", "1e12", "-5", "40,40", "40,abc",
                                    ",".join(str(d) for d in range(1, 201)), "40,1100"])
def test_plan_depths_are_refused_before_anything_is_written(tmp_path, depths):
    """'nan' and '0' left a half-written folder that blocked the rerun; 'inf' and '1e12' failed
    after 10 s naming a scene field; 200 depths wrote 654 PNGs in 60 s. 1100 mm is beyond 90 %
    of the demo rig's 1200 mm focal distance (checked once the rig is loaded)."""
    result = sac("plan", "--calibration", f"--depths={depths}", "--out", "p", "--quiet",
                 cwd=tmp_path)
    assert result.returncode == 2 and "--depths" in result.stderr, result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("sac: error:")
    assert len([l for l in result.stderr.splitlines() if l.startswith("sac")]) == 1
    assert os.listdir(tmp_path) == []

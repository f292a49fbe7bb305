"""napari itself opens each folder kind through our npe2 reader (its own ``viewer.open``, the
plugin found through the ``napari.manifest`` entry point), at physical scale in millimetres;
the depth map's NaN is transparent; a 3D view of the sweep is drawn. napari draws only with
OpenGL, which Qt's offscreen platform lacks, so it runs in a subprocess on an Xvfb display
(about 30 s: napari's start, one viewer for every folder)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "devices"))
import xvfb_screens  # noqa: E402

CHILD = Path(__file__).parent / "napari_child.py"
MM = "millimeter"


@pytest.fixture(scope="module")
def opened(folder_kinds, tmp_path_factory):
    pytest.importorskip("napari")
    shot = tmp_path_factory.mktemp("napari") / "sweep-3d.png"
    job = {"folders": {k: str(v) for k, v in folder_kinds.items()}, "shot": str(shot),
           "samples": ["relief", "camera-frame"]}
    with xvfb_screens.xvfb_monitors([("DESK", 1280, 1024)], split=False) as (display, _):
        env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_API="pyside6")
        proc = subprocess.run([sys.executable, str(CHILD), json.dumps(job)], env=env,
                              capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    layers = {}
    for r in records:
        if "kind" in r:
            layers.setdefault(r["kind"], {})[r["name"]] = r
    return layers, records


pytestmark = [pytest.mark.xvfb,
              pytest.mark.skipif(xvfb_screens.XVFB is None, reason="needs Xvfb")]


def test_napari_opens_a_sweep_and_its_store_at_physical_scale(opened, folder_kinds):
    from engine.omezarr.read import open_volume

    layers, _ = opened
    root = open_volume(folder_kinds["volume"]).images[""]
    for kind in ("sweep", "volume"):
        stack, depth = layers[kind]["cross-sections"], layers[kind]["depth map"]
        assert stack["type"] == "Image" and stack["shape"] == list(root.levels[0].shape)
        assert stack["levels"] == len(root.levels) > 1
        assert stack["scale"] == pytest.approx(root.scale)
        assert stack["translate"] == pytest.approx(root.translation)
        assert stack["units"] == [MM] * 3 and depth["units"] == [MM] * 2
        assert depth["colormap"] == "turbo" and depth["scale"] == pytest.approx(root.scale[1:])
        assert {"confocal + SAP over SAP", "confidence"} <= set(layers[kind])


def test_napari_opens_results_sessions_and_live_folders(opened):
    layers, _ = opened
    for kind in ("result", "result-zarr"):
        assert layers[kind]["holdout matte"]["type"] == "Labels"
        assert layers[kind]["confocal normalized"]["units"] == [MM] * 2
    frames = layers["session"]["frames"]
    assert frames["type"] == "Image" and frames["dtype"] == "uint16"
    assert frames["shape"][0] == 1 + 4                          # floodlit + 4 trials
    video = layers["live"]["live video"]
    assert video["units"][1:] == [MM] * 2 and video["shape"][0] >= 2
    assert layers["sample relief"]["true depth (relief)"]["units"] == [MM] * 2
    assert layers["sample camera-frame"]["floodlit camera frame (soldier)"]["dtype"] == "uint16"


def test_the_depth_maps_nan_is_transparent_and_the_3d_view_is_drawn(opened):
    """Under the depth map a white sheet shows through exactly its NaN pixels: 31.81% white
    for 31.88% NaN on the README sweep (edges resample); 0.03 allowed. A NaN drawn in any
    colour would leave no white."""
    _, records = opened
    check = next(r for r in records if "nan_fraction" in r)
    assert check["nan_fraction"] > 0.05
    assert check["white_fraction"] == pytest.approx(check["nan_fraction"], abs=0.03)
    shot = next(r for r in records if "shot" in r)
    assert Path(shot["shot"]).is_file() and shot["mean"] > 5          # not a black canvas

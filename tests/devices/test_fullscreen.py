"""Fullscreen projector under Xvfb with two named screens: a screenshot equals the frame.

Each case runs in a subprocess on Qt's xcb platform (the suite itself stays offscreen).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from engine.devices.fullscreen import FullscreenProjector
from engine.errors import SacError

sys.path.insert(0, str(Path(__file__).parent))
import xvfb_screens  # noqa: E402

CHILD = Path(__file__).parent / "fullscreen_child.py"
SCREENS = [("DESK", 800, 600), ("PROJ", 1024, 768)]

needs_xvfb = pytest.mark.skipif(xvfb_screens.XVFB is None or not xvfb_screens.HAVE_XLIBS,
                                reason="needs Xvfb, libX11 and libXrandr")


@pytest.fixture(scope="module")
def two_screens():
    with xvfb_screens.xvfb_monitors(SCREENS) as server:
        yield server


def run_child(display, job, *, scale="1"):
    env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_SCALE_FACTOR=scale)
    proc = subprocess.run([sys.executable, str(CHILD), json.dumps({"display": display, **job})],
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]


def check_frames(records, n):
    frames = [r for r in records if "frame_id" in r]
    assert [r["frame_id"] for r in frames] == [100 + i for i in range(n)]
    for r in frames:
        assert r["mismatched_px"] == 0, r
        assert r["decoded_id"] == r["frame_id"]
        # The presentation time lies inside the call that waited for it.
        assert r["show_started_s"] <= r["presented_s"] <= r["show_returned_s"]
    return frames


@needs_xvfb
@pytest.mark.xvfb
@pytest.mark.parametrize("case", [
    {"mode": "pump"},                          # standalone: the adapter owns the application
    {"mode": "thread", "colour": True},        # inside a GUI: open(), show() from a worker
    {"mode": "pump", "dtype": "uint16"},       # 16-bit frames reach the 8-bit display rounded
    {"mode": "serve"},                         # sac acquire: worker shows, main thread serves
])
def test_second_screen_shows_each_frame_pixel_for_pixel(two_screens, case):
    display, rects = two_screens
    records = run_child(display, {"screen": "PROJ", "shape_rc": [768, 1024], "frames": 3,
                                  "rect": rects["PROJ"], "seed": 7, **case})
    assert records[0]["dpr"] == 1.0 and records[0]["backend"] in ("opengl", "raster")
    if records[0].get("backend") == "opengl" and "swap_interval" in records[0]:
        assert isinstance(records[0]["swap_interval"], int)
    check_frames(records, 3)
    if case["mode"] in ("thread", "serve"):
        assert records[1]["worker_thread"] != records[0]["gui_thread"]
    if case["mode"] == "serve":
        assert records[-1] == {"served": True}


@needs_xvfb
@pytest.mark.xvfb
def test_scale_factor_125_is_exact_or_refused(two_screens):
    display, rects = two_screens
    job = {"mode": "pump", "screen": "PROJ", "shape_rc": [768, 1024], "frames": 2,
           "rect": rects["PROJ"]}
    records = run_child(display, job, scale="1.25")
    if "refused" in records[0]:
        assert "device pixel ratio 1.25" in records[0]["refused"]
    else:
        assert records[0]["dpr"] == 1.25
        check_frames(records, 2)
    # Qt's OpenGL paint engine lands a row off at this ratio: asked for explicitly, refused.
    records = run_child(display, {**job, "backend": "opengl"}, scale="1.25")
    assert "device pixel ratio 1.25" in records[0]["refused"]


@needs_xvfb
@pytest.mark.xvfb
def test_unknown_screen_and_wrong_size_are_refused_with_the_names(two_screens):
    display, _ = two_screens
    records = run_child(display, {"mode": "errors", "attempts": [
        ["HDMI-1", [768, 1024]], ["PROJ", [600, 800]]]})
    names = [s[0] for s in records[0]["screens"]]
    assert {"DESK", "PROJ"} <= set(names)
    assert dict((s[0], tuple(s[1])) for s in records[0]["screens"])["PROJ"] == (1024, 768)
    unknown, size = records[1]["refused"], records[2]["refused"]
    assert "'HDMI-1'" in unknown and "DESK" in unknown and "PROJ" in unknown
    assert "1024x768" in size and "800x600" in size


@needs_xvfb
@pytest.mark.xvfb
def test_a_single_screen_is_refused():
    with xvfb_screens.xvfb_monitors([("screen", 640, 480)], split=False) as (display, _):
        records = run_child(display, {"mode": "errors", "attempts": [["screen", [480, 640]]]})
    assert [s[0] for s in records[0]["screens"]] == ["screen"]
    assert "needs its own screen; Qt sees only screen" in records[1]["refused"]


@needs_xvfb
@pytest.mark.xvfb
def test_show_from_a_worker_times_out_when_the_gui_thread_does_not_serve(two_screens):
    display, _ = two_screens
    [result] = run_child(display, {"mode": "unserved", "screen": "PROJ", "shape_rc": [768, 1024]})
    assert "frame 1 not presented within 0.5 s" in result["error"]
    assert 0.5 <= result["waited_s"] < 3


def test_bad_parameters_need_no_display():
    with pytest.raises(SacError, match="frame_shape"):
        FullscreenProjector("PROJ", frame_shape=(2, 768, 1024))
    with pytest.raises(SacError, match="frame_dtype"):
        FullscreenProjector("PROJ", frame_shape=(1, 768, 1024, 3), frame_dtype="uint16")
    with pytest.raises(SacError, match="backend"):
        FullscreenProjector("PROJ", frame_shape=(1, 768, 1024), backend="vulkan")
    with pytest.raises(SacError, match="before open"):
        FullscreenProjector("PROJ", frame_shape=(1, 4, 4)).show(None, frame_id=0)

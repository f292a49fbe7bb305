"""Under Xvfb with named screens, started from the GUI: the projector window goes fullscreen
on the projector's screen and shows every frame the sequencer sends, pixel for pixel; a screen
of the wrong size is refused with a message. Runs in a subprocess on Qt's xcb platform."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "devices"))
import xvfb_screens  # noqa: E402

CHILD = Path(__file__).parent / "projector_child.py"
# The demo rig's projector is 576x576; WRONG is not.
SCREENS = [("DESK", 800, 600), ("WRONG", 640, 480), ("PROJ", 576, 576)]


@pytest.mark.xvfb
@pytest.mark.skipif(xvfb_screens.XVFB is None or not xvfb_screens.HAVE_XLIBS,
                    reason="needs Xvfb, libX11 and libXrandr")
def test_projector_window_shows_every_frame_the_sequencer_sends(tmp_path):
    with xvfb_screens.xvfb_monitors(SCREENS) as (display, rects):
        job = {"display": display, "rects": rects, "screens": ["WRONG", "PROJ"], "trials": 8,
               "workdir": str(tmp_path)}
        env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_SCALE_FACTOR="1")
        proc = subprocess.run([sys.executable, str(CHILD), json.dumps(job)], env=env,
                              capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    wrong, right = (r for r in records if "opened" in r)
    assert not wrong["opened"] and "640x480" in wrong["message"] and "576x576" in wrong["message"]
    assert right["opened"], right
    window = next(r for r in records if "backend" in r)
    assert window["window_screen"] == "PROJ" and window["fullscreen"]
    frames = [r for r in records if "frame_id" in r]
    # floodlit + 8 trials, in order, each on screen exactly as sent.
    assert [r["frame_id"] for r in frames] == list(range(9))
    assert all(r["mismatched_px"] == 0 for r in frames), frames
    assert len({r["lit_px"] for r in frames}) > 2  # the trials really differ
    assert records[-1]["state"] == "done", records[-1]
    # The session has every step, each stamped with the window's own presentation time.
    session = next((tmp_path / "sessions").iterdir())
    entries = [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()]
    assert [e["meta"]["presented_s"] for e in entries] == [r["presented_s"] for r in frames]

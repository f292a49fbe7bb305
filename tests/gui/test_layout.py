"""Under Xvfb at 1600x1000 and 1280x800: the lab window at its first-start size fits the
screen, every image pane's image gets at least 60% of its pane, no dock tab bar lies over
another widget (also once the saved layout is restored), and on every tab and dock page no
title is cut, no tick labels overlap, no axis title is longer than its axis and the longest
status message is shown whole (all measured from the widgets' geometry and fonts,
``sacapp.layout``); a shortcut typed into a spin box fires. Runs in a subprocess on Qt's xcb
platform."""

import contextlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "devices"))
import xvfb_screens  # noqa: E402

CHILD = Path(__file__).parent / "layout_child.py"
SCREENS = [(1600, 1000), (1280, 800)]


@pytest.fixture(scope="module")
def children(tmp_path_factory):
    """Both screens' children, started at once, each on its own Xvfb server: a child spends
    about half its 15 s waiting for the layout on each of 4 tabs x 7 dock pages, so the two
    wait at the same time (what each measures is unchanged)."""
    with contextlib.ExitStack() as stack:
        running = {}
        for width, height in SCREENS:
            display, _ = stack.enter_context(
                xvfb_screens.xvfb_monitors([("DESK", width, height)], split=False))
            env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_SCALE_FACTOR="1")
            job = {"workdir": str(tmp_path_factory.mktemp(f"layout-{width}x{height}")), "trials": 4}
            running[width, height] = subprocess.Popen(
                [sys.executable, str(CHILD), json.dumps(job)], env=env, text=True,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            stack.callback(running[width, height].kill)
        yield running


@pytest.mark.xvfb
@pytest.mark.skipif(xvfb_screens.XVFB is None, reason="needs Xvfb")
@pytest.mark.parametrize("width, height", SCREENS)
def test_images_get_most_of_their_panes_and_no_tab_overlaps(children, width, height):
    proc = children[width, height]
    stdout, stderr = proc.communicate(timeout=240)
    assert proc.returncode == 0, stderr[-3000:]
    records = [json.loads(line) for line in stdout.splitlines() if line.startswith("{")]
    panes = [r for r in records if "occupancy" in r]
    # Every tab's panes were measured: live (3), results (2), and the docks' previews.
    assert {r["tab"] for r in panes} >= {"Live", "Results"} and len(panes) >= 9, panes
    small = [r for r in panes if r["occupancy"] < 0.6]
    assert not small, small
    (readable,) = (r for r in records if "titles" in r)
    # Seen on main 7d73f65: "SAP at the foca", "Matt", "Lit (S", the convergence plot's 1-2-5
    # labels stacked, the focus bars' region numbers run together, the timing line cut.
    assert readable["titles"] == [] and readable["ticks"] == [], readable
    assert len(readable["message"]) > 150 and not readable["message_cut"], readable
    first, restored = (r for r in records if "overlaps" in r)
    assert first["overlaps"] == [] and restored["overlaps"] == [], (first, restored)
    assert first["window"][0] <= first["screen"][0] and first["window"][1] <= first["screen"][1]
    assert first["window"][0] >= 0.9 * width * 0.9  # fills most of the screen
    assert restored["window"] == first["window"]
    # On the X server too, F6 typed into a spin box snaps a frame.
    shortcut = next(r for r in records if r.get("when") == "shortcut")
    assert shortcut["snapped"], shortcut

"""``sac screens`` lists the screens by name, and says which fit the rig's projector."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import xvfb_screens  # noqa: E402


@pytest.mark.xvfb
@pytest.mark.skipif(xvfb_screens.XVFB is None or not xvfb_screens.HAVE_XLIBS,
                    reason="needs Xvfb, libX11 and libXrandr")
def test_sac_screens_names_each_screen_and_the_one_that_fits():
    with xvfb_screens.xvfb_monitors([("DESK", 800, 600), ("PROJ", 576, 576)]) as (display, _):
        env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_SCALE_FACTOR="1")
        out = subprocess.run([sys.executable, "-m", "engine.cli.main", "screens", "--rig", "demo"],
                             env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = {line.split("\t")[0]: line for line in out.stdout.splitlines()}
    assert "576x576 px" in lines["PROJ"] and "fits the projector" in lines["PROJ"]
    assert "800x600 px" in lines["DESK"] and "does not match the projector's 576x576" in lines["DESK"]

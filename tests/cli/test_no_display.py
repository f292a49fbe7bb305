"""Without a display: sacapp --help/--version work; sacapp, sac screens and a fullscreen:
projector say so in one line (what to set or install) and exit 2, with no Qt abort."""

import os
import subprocess
import sys

import pytest

from engine.devices.display import display_problem

NO_DISPLAY = {k: v for k, v in os.environ.items()
              if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}


def run(*argv, env=NO_DISPLAY, cwd=None):
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=120)


def sacapp(*args):
    return run("-c", "import sys; from sacapp.main import main; sys.exit(main())", *args)


def test_sacapp_help_and_version_need_no_display():
    help_ = sacapp("--help")
    assert help_.returncode == 0 and "usage: sacapp" in help_.stdout and not help_.stderr
    version = sacapp("--version")
    assert version.returncode == 0 and version.stdout.startswith("sacapp ")


@pytest.mark.parametrize("argv", [
    ["-c", "import sys; from sacapp.main import main; sys.exit(main())"],
    ["-m", "engine.cli.main", "screens", "--rig", "demo"],
    ["-m", "engine.cli.main", "calibrate", "--rig", "demo", "--projector", "fullscreen:HDMI-1",
     "--camera", "opencv:0", "--out", "calib.json"],
], ids=["sacapp", "sac screens", "fullscreen projector"])
def test_without_a_display_one_line_and_exit_2(argv, tmp_path):
    result = run(*argv, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "DISPLAY is not set" in lines[0] and "xvfb-run" in lines[0]
    assert not (tmp_path / "calib.json").exists()


def test_an_unreachable_x_server_and_missing_wayland_socket_are_named():
    assert "DISPLAY=:97" in display_problem({"DISPLAY": ":97"}, platform="linux")
    assert "wayland-9" in display_problem({"WAYLAND_DISPLAY": "wayland-9", "XDG_RUNTIME_DIR": "/nonexistent"},
                                          platform="linux")
    assert display_problem({"QT_QPA_PLATFORM": "offscreen"}, platform="linux") is None
    assert display_problem({}, platform="win32") is None

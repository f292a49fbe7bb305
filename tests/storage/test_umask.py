"""Written files follow the umask, as any file the user creates: a calibration, a TIFF, a
preview PNG and a sidecar are 0644 under umask 022 and 0600 under umask 077 (not 0600 always)."""

import os
import stat

import numpy as np
import pytest

from engine.calib.io import save_calibration
from engine.devices.simulated import SimulatedBench
from engine.imageio import write_png
from engine.sidecar import write_sidecar
from engine.tiffio import write_tiff


@pytest.fixture
def umask():
    old = os.umask(0o022)
    yield os.umask
    os.umask(old)


@pytest.mark.parametrize("mask,mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_follow_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    calibration = SimulatedBench("demo", "screen", seed=0).calibration_truth()
    written = [save_calibration(tmp_path / "calib.json", calibration),
               write_tiff(tmp_path / "image.tif", np.zeros((4, 4), np.float32), pixel_mm=0.3),
               write_png(tmp_path / "preview.png", np.zeros((4, 4), np.uint8)),
               write_sidecar(tmp_path, command="sac test", parameters={})]
    for path in written:
        assert stat.S_IMODE(path.stat().st_mode) == mode, path.name

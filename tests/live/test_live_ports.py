"""Live mode through the device ports (as on real devices) gives what the simulated source gives;
sac live with real device specs needs a calibration."""

import subprocess
import sys

import numpy as np

from engine.devices.simulated import SimulatedBench
from engine.live.session import LiveSession, port_capture
from engine.live.simulated import SimulatedLiveSource
from engine.patterns.sequence import generate


def test_live_through_the_ports_equals_the_simulated_source():
    bench = SimulatedBench("demo", "soldier", seed=2)
    source = SimulatedLiveSource("demo", "soldier", seed=2)
    cal = bench.calibration_truth()
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=4, tile_px=16, margin_px=2)
    bench.projector.open()
    bench.camera.open()
    images = []
    for capture in (port_capture(bench.projector, bench.camera, cal.camera_format), source):
        session = LiveSession(cal, patterns, capture, window=4)
        for _ in range(5):
            session.step()
        images.append(session.images(sap=False).confocal_sap.image)
    # the camera's noise follows the frame id shown, the source's the trial: the same frames
    np.testing.assert_array_equal(images[0], images[1])


def test_sac_live_on_real_devices_needs_a_calibration(tmp_path):
    result = subprocess.run([sys.executable, "-m", "engine.cli.main", "live", "--projector", "null",
                             "--camera", f"folder:{tmp_path}", "--out", str(tmp_path / "out")],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "--calib" in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1

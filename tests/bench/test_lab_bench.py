"""The lab model on a bench file: the simulated bench is one bench; real device ports with a
measured calibration work the same way, with no simulator behind them."""

import json

import cv2
import numpy as np
import pytest

from engine.bench.devices import DeviceBench, open_bench_file
from engine.lab.model import LabModel


@pytest.fixture(scope="module")
def truth():
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    return calibration_from_truth(build_rig(load_rig("demo")))


def test_the_shipped_simulated_bench_opens_in_the_lab_with_its_truth(truth):
    model = LabModel()
    model.set_bench_file(open_bench_file(None))
    assert model.rig_name == "demo" and model.scene_name == "soldier"
    assert model.truth() is not None and model.calibration.source == "simulator-truth"
    frame = model.snap()
    assert frame.image.shape == (1, 1152, 1152) and frame.image.max() > 0


def test_real_ports_and_a_calibration_file_drive_the_lab_without_a_simulator(tmp_path, truth):
    from engine.calib.io import save_calibration

    save_calibration(tmp_path / "calib.json", truth)
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 4096, (1152, 1152), dtype=np.uint16) for _ in range(2)]
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"cam{i:04d}.png"), f)
    bench = {"schema": "sac-bench", "schema_version": 1, "name": "replay", "rig": "demo",
             "calibration": "calib.json", "projector": {"adapter": "null", "response": {"gamma": 2.0}},
             "camera": {"adapter": "opencv", "source": "cam%04d.png"}}
    (tmp_path / "bench.json").write_text(json.dumps(bench))
    opened = open_bench_file(tmp_path / "bench.json")
    assert isinstance(opened.bench, DeviceBench)
    model = LabModel()
    model.set_bench_file(opened)
    assert model.truth() is None  # no simulator behind these ports
    assert model.calibration_path == str(tmp_path / "calib.json")
    np.testing.assert_array_equal(model.calibration.cameras[3].frame_from_ref,
                                  truth.cameras[3].frame_from_ref)
    assert model.projector_format() == ((1, 576, 576), np.dtype(np.uint8))
    np.testing.assert_array_equal(model.snap().image[0], frames[0])  # the file, as captured
    # the bench's projector response (the calibration has none: a linear projector) is used,
    # also for a calibration used later (the wizard's)
    from engine.calib.radiometric import projector_response_of

    assert "projector" not in truth.radiometry
    assert projector_response_of(model.calibration).kind == "gamma"
    model.use_calibration(truth)
    assert projector_response_of(model.calibration).kind == "gamma"
    assert model.calibration.radiometry["projector_source"] == "bench 'replay'"

"""``sac acquire`` then ``sac reconstruct``: the same images as the in-memory path."""

import cv2
import numpy as np
import pytest

from engine.cli.main import main
from engine.demo.acquire import confocal_run
from engine.devices.simulated import SimulatedBench
from engine.pipeline.products import make_products, single_view

TRIALS = 8
PATTERN = dict(family="sinuous", trials=TRIALS, tile_px=16, margin_px=2, seed=3)


@pytest.fixture(scope="module")
def reconstructed(tmp_path_factory):
    root = tmp_path_factory.mktemp("rec")
    session, out = root / "session", root / "out"
    assert main(["acquire", "--rig", "demo", "--scene", "plant", "--pattern", "sinuous", "--trials", str(TRIALS),
                 "--tile-px", "16", "--margin-px", "2", "--seed", "3", "--out", str(session), "--quiet"]) == 0
    before = sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in session.rglob("*"))
    assert main(["reconstruct", str(session), "--out", str(out)]) == 0
    after = sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in session.rglob("*"))
    return out, before, after


def test_reconstruction_equals_the_in_memory_path(reconstructed):
    out, _, _ = reconstructed
    bench = SimulatedBench("demo", "plant", seed=3)
    products = make_products(confocal_run(bench, bench.calibration_truth(), **PATTERN))
    cam = products.camera
    for name, estimate in [("confocal-normalized", single_view(products.confocal["normalized"], cam)),
                           ("confocal-plus-SAP", products.confocal_sap), ("SAP", products.sap),
                           ("floodlit-one-view", single_view(products.floodlit, cam))]:
        disk = cv2.imread(str(out / f"{name}.tif"), cv2.IMREAD_UNCHANGED)
        memory = np.where(estimate.valid, estimate.image, np.nan)
        assert np.array_equal(np.isnan(disk), np.isnan(memory)), name
        # the float32 TIFF round trip: rounding only, by construction
        np.testing.assert_allclose(disk[~np.isnan(disk)], memory[~np.isnan(memory)], rtol=1e-5, atol=1e-7,
                                   err_msg=name)
        assert np.nanstd(disk) > 0


def test_reconstruct_leaves_the_session_untouched(reconstructed):
    _, before, after = reconstructed
    assert before == after


def test_reconstruct_refuses_bad_folders(tmp_path, capsys):
    assert main(["reconstruct", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_matte_frames_are_linear_in_light_through_a_gamma_projector():
    """A calibrated gamma-2.2 projector: the matte's grey levels come out as that much light."""
    import dataclasses

    from engine.calib.radiometric import Response
    from engine.pipeline.products import matte_frame

    bench = SimulatedBench("demo", "screen")
    calib = bench.calibration_truth()
    codes = np.linspace(0, 255, 256)
    gamma = Response("gamma", codes, ((codes / 255) ** 2.2)[:, None], 255).to_json()
    calib = dataclasses.replace(calib, radiometry={**calib.radiometry, "projector": gamma})
    alpha = np.full(calib.ref_shape_rc, 0.25, np.float32)
    frame = matte_frame(alpha, calib)
    row0, col0, rows, cols = calib.projectors[5].region_rc
    inside = frame[0, row0 + rows // 2, col0 + cols // 2]
    assert (inside / 255.0) ** 2.2 == pytest.approx(0.25, abs=0.01)
    binary = matte_frame(np.ones(calib.ref_shape_rc, np.float32), calib)
    assert binary[0, row0 + rows // 2, col0 + cols // 2] == 255

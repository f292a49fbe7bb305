"""The calibration procedure on the simulated demo bench: geometry measured from images agrees
with the simulator's truth, the demo's figures hold on it, and radiometric calibration undoes a
gamma camera."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from engine.calib.io import load_calibration, save_calibration
from engine.calib.board import board_lattice
from engine.calib.procedure import (calibrate, compare_with_truth, layout_of_rig,
                                    flat_frame, measure_radiometry, shoot)
from engine.devices.sim_stations import simulated_stations
from engine.calib.regions import find_regions
from engine.demo.run import blocks_contrast, run_demo
from engine.errors import SacError
from engine.sim.truth import calibration_from_truth


PRINTED = []  # what the terminal review printed while ``measured`` was taken


LATE_AT = (9, 27, 40)  # a card Gray-code pattern, the card's white frame, a P0 Gray-code frame


def _late_captures(devices_at, numbers):
    """Stations whose camera delivers, at the given capture numbers (1-based, over the run),
    the previous capture again: exposed before the projector switched frames."""
    from engine.bench.camera_passthrough import CameraPassThrough

    state = {"count": 0, "last": None}

    class Late(CameraPassThrough):
        def __init__(self, camera):
            self.camera = camera

        def capture(self, **kwargs):
            state["count"] += 1
            if state["count"] in numbers and state["last"] is not None:
                return state["last"]
            state["last"] = self.camera.capture(**kwargs)
            return state["last"]

    def late(surface, depth_mm):
        projector, camera = devices_at(surface, depth_mm)
        return projector, Late(camera)

    late.geometry = devices_at.geometry
    return late


@pytest.fixture(scope="module")
def measured():
    """The demo bench measured through the frame check, with late captures injected, and an
    operator at the terminal who retakes the last station (what ``sac calibrate --review``
    and real devices do)."""
    import contextlib
    import io
    from unittest import mock

    from engine.bench.frame_check import checked_stations
    from engine.bench.stations import terminal_review

    layout = layout_of_rig("demo")
    stations = checked_stations(_late_captures(simulated_stations("demo"), LATE_AT), layout.frame_id)
    stations.review = terminal_review
    answers = iter([""] * 5 + ["r"] + [""] * 20)
    out = io.StringIO()
    with mock.patch("builtins.input", lambda prompt="": next(answers)), contextlib.redirect_stdout(out):
        calibration = calibrate(stations, layout)
    PRINTED.append((out.getvalue(), stations.retaken()))
    return calibration, calibration_from_truth(stations.geometry)


def test_late_captures_are_caught_and_taken_again(measured):
    # one per injected late capture, among the card's own Gray code too (checked by change)
    assert PRINTED[-1][1] == len(LATE_AT)


def test_each_station_is_summarised_and_a_retake_taken_again(measured):
    printed = PRINTED[-1][0]
    lines = printed.splitlines()
    # every station once, the board at 80 mm twice; the radiometry's board and screen at 0 mm
    assert lines.count("checker board at 80 mm: 16 of 16 mirror regions found") == 2
    assert "retaking the checker board at 80 mm" in lines
    for station in ("diffuse screen at 40 mm", "checker board at 40 mm", "diffuse screen at 80 mm"):
        assert lines.count(f"{station}: 16 of 16 mirror regions found") == 1, station
    for station in ("diffuse screen at 0 mm", "checker board at 0 mm"):
        assert lines.count(f"{station}: 16 of 16 mirror regions found") == 2, station
    decoded = [line for line in lines if line.startswith("Gray code decoded per region: ")]
    corners = [line for line in lines if line.startswith("checker corners per searched view: ")]
    levels = [line for line in lines if line.startswith("median level per region (of white): ")]
    assert len(decoded) == 3 and len(corners) == 4 and len(levels) == 2
    assert not [line for line in lines if line.startswith("PROBLEM")], printed
    print("\n".join(decoded[-1:] + corners[-1:] + levels))


@pytest.fixture(scope="module")
def blocks_truth(demo_reports):
    return demo_reports("blocks")["figures"]


def test_geometry_from_images_agrees_with_truth(measured):
    calibration, truth = measured
    cmp = compare_with_truth(calibration, truth)
    # measured: mean 0.12 ref px over all 32 devices (worst device 0.14), max 0.32; IoU 1.000;
    # parallax shifts at 50 mm within 0.11 % of the largest
    assert all(d["mean_ref_px"] <= 0.3 for d in cmp["devices"].values()), cmp["devices"]
    assert cmp["max_ref_px"] < 0.6
    print(f"vs truth (late captures retaken): mean {cmp['mean_ref_px']:.3f} ref px, max "
          f"{cmp['max_ref_px']:.3f}, parallax {100 * cmp['parallax_rel_err']:.2f} %")
    assert all(d["orientation_agrees"] for d in cmp["devices"].values())
    # measured at the suite's draw (scripts/threshold-figures): max 0.368 ref px (1.63x), IoU 1.0,
    # parallax 0.11 % (18x)
    assert cmp["min_iou"] >= 0.99
    assert cmp["parallax_rel_err"] <= 0.02
    assert calibration.source == "measured"
    # every height is 1200 mm: the fitted heights' scatter is not read as shape
    assert calibration.errors["parallax"]["heights"]["shrink"] == 0.0
    assert all(d.height_mm is None for d in calibration.projectors + calibration.cameras)
    # the self-reported camera errors are the Gray-code fits' (integer codes: ~0.3 px rms)
    assert all(calibration.errors[f"C{k}"]["mean_ref_px"] < 0.5 for k in range(16))


def test_saved_file_round_trips(measured, tmp_path):
    calibration, _ = measured
    path = save_calibration(tmp_path / "calib.json", calibration)
    back = load_calibration(path, rig_name="demo")
    for a, b in zip(back.projectors, calibration.projectors):
        assert np.allclose(a.frame_from_ref, b.frame_from_ref) and a.region_rc == b.region_rc
    with pytest.raises(SacError, match="not 'paper'"):
        load_calibration(path, rig_name="paper")


def test_demo_figures_hold_on_the_measured_calibration(measured, blocks_truth):
    calibration, _ = measured
    on_measured = run_demo("blocks", calibration=calibration)["figures"]
    for figures in (blocks_truth, on_measured):  # the thresholds of tests/demo/test_scenes.py
        # measured on the truth: residual 0.0063, gain 1.400, scanned 13.4 (margins there)
        contrast, scanned = figures["contrast"], figures["scanned"]
        assert contrast["off_pixels"] > 3000 and contrast["on_pixels"] > 3000
        assert abs(contrast["off_plane_residual"]) <= 0.10
        assert contrast["differential_gain"] >= 1.25
        assert scanned["scanned_on_over_off"] >= scanned["projectors"] / 2
    # measured -0.028 vs -0.013 on truth: the demo's central camera is a four-way tie on a 4x4
    # array (C5, C6, C9, C10) that the measured apertures break towards C9, the truth's C10
    a, b = blocks_truth["contrast"], on_measured["contrast"]
    assert abs(a["off_plane_residual"] - b["off_plane_residual"]) < 0.03, (a, b)
    assert b["differential_gain"] == pytest.approx(a["differential_gain"], rel=0.1)
    assert b["normalized_on"] == pytest.approx(a["normalized_on"], rel=0.1)


def test_plant_matte_holds_on_the_measured_calibration(measured, demo_reports):
    calibration, _ = measured
    truth_figures = demo_reports("plant")["figures"]
    figures = run_demo("plant", calibration=calibration)["figures"]
    for f in (truth_figures, figures):  # the thresholds of tests/demo/test_scenes.py
        # measured 0.957 / 2.50 on the truth (tests/demo/test_scenes.py gives the margins)
        assert f["plant_matte_iou"] >= 0.93
        assert f["matte"]["lit_holdout_on_target_over_elsewhere"] > 1.8
        assert f["matte"]["lit_inverse_on_target_over_elsewhere"] < 0.5
    # measured 0.964 on the measured calibration, 0.965 on the truth
    assert abs(figures["plant_matte_iou"] - truth_figures["plant_matte_iou"]) < 0.01


def test_gamma_devices_linear_again_after_radiometric_calibration(blocks_truth, tmp_path):
    from engine.rigs.schema import load_rig_document

    doc = load_rig_document("demo")
    doc["name"] = "demo-gamma"
    doc["camera"].update(response="gamma", response_gamma=2.2)
    doc["projector"]["gamma"] = 2.2
    rig_path = tmp_path / "demo-gamma.json"
    rig_path.write_text(json.dumps(doc))
    stations = simulated_stations(doc)
    layout = layout_of_rig(rig_path)
    projector, camera = stations("screen", 0.0)
    ids = iter(range(1, 10_000))
    pf = layout.projector_format
    black, flood = shoot(projector, camera, np.concatenate([flat_frame(pf, 0), flat_frame(pf, 255)]), ids)[:, 0]
    regions = find_regions(flood, black, expected=16, exclude_rc=[layout.frame_id["camera_rc"]])
    radiometry, figures = measure_radiometry(stations, layout, regions, black, ids)
    # a gamma-2.2 projector gives a fifth of the light at half level; measured through the
    # linearised gamma camera the curve says so
    assert figures["projector_half_level_light"] == pytest.approx(0.5 ** 2.2, abs=0.03)
    truth = calibration_from_truth(stations.geometry)
    # the geometry is the demo's (tested above); only the responses differ here
    without, with_measured = replace(truth, radiometry={}), replace(truth, radiometry=radiometry)
    linear = blocks_truth["contrast"]["off_plane_residual"]
    # 8 trials (not the recipe's 32): one run's residual scatters +-0.3%, far below the 2% asked;
    # the coded run's contrast alone (run_demo's figures without its scanned run and mattes)
    raw, fixed = (blocks_contrast(rig=str(rig_path), calibration=calibration, trials=8)
                  ["off_plane_residual"] for calibration in (without, with_measured))
    # measured: linear rig -0.013, gamma devices uncorrected 0.43, with the measured responses -0.019
    assert abs(raw - linear) > 0.2, (raw, linear)
    assert abs(fixed - linear) < 0.02, (fixed, linear)


def test_board_not_found_names_the_device_and_count():
    flat = np.full((300, 300), 1000, np.uint16)
    with pytest.raises(SacError, match=r"C3: checker board not found in region .* \(0 corners found, need 36\)"):
        board_lattice(flat, (0, 0, 300, 300), square_mm=5.0, name="C3")


def test_cli_bad_depth_is_one_line_exit_2(tmp_path):
    result = subprocess.run([sys.executable, "-m", "engine.cli.main", "calibrate", "--rig", "demo",
                             "--out", str(tmp_path / "c.json"), "--depths=-5"], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "--depths" in result.stderr
    assert not (tmp_path / "c.json").exists()


class _Flat:
    """A projector that shows anything and a camera that always returns one frame."""

    def __init__(self, level, shape_rc):
        self.level, self.shape_rc, self.exposure_s, self.gain = level, shape_rc, 0.05, 1.0

    def show(self, frame, *, frame_id):
        pass

    def capture(self):
        from engine.base.ports import CapturedFrame
        return CapturedFrame(np.full((1, *self.shape_rc), self.level, np.uint16), 0.0, self.exposure_s)


@pytest.mark.parametrize("level, word", [(4095, "over-exposed"), (64, "under-exposed")])
def test_bracket_all_over_or_under_exposed_is_refused(level, word):
    layout = layout_of_rig("demo")
    device = _Flat(level, layout.camera_format.shape_rc)
    regions = [(40, 40, 200, 200)]
    black = np.full(layout.camera_format.shape_rc, 64, np.uint16)
    with pytest.raises(SacError, match=f"camera bracket: all 7 brackets are {word}"):
        measure_radiometry(lambda surface, depth: (device, device), layout, regions, black, iter(range(100)))


def test_cli_review_asks_on_stdin_and_quits_on_q_with_one_line(tmp_path):
    """``sac calibrate --review`` reads the operator's answers from stdin (the retake itself,
    through the same ``terminal_review``, is in ``measured``: a whole run costs 25 s more)."""
    result = subprocess.run([sys.executable, "-m", "engine.cli.main", "calibrate", "--rig", "demo",
                             "--review", "--quiet", "--out", tmp_path / "c.json"],
                            input="x\nq\n", capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "stopped by the operator at the diffuse screen at 0 mm" in result.stderr
    assert result.stdout.count("diffuse screen at 0 mm: 16 of 16 mirror regions found") == 1
    assert "'x': answer [Enter] accept, r retake, q quit" in result.stdout
    assert not (tmp_path / "c.json").exists()

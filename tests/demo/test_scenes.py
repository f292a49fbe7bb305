"""The reconstruction issue's figures, measured by ``sac demo`` against ground truth."""

import json

import numpy as np
import pytest



@pytest.fixture
def reports(demo_reports):
    return demo_reports


def test_blocks_residual_differential_and_scanned_contrast(reports):
    figures = reports("blocks")["figures"]
    contrast, scanned = figures["contrast"], figures["scanned"]
    # measured over seed offsets 0-2 (scripts/threshold-figures; camera 9): 21 804 / 36 032 pixels
    # (7x); residual 0.005-0.014 (7x); differential gain 1.400-1.511 (the design note's
    # sqrt 2 = 1.41; on the gain over 1, 0.40 against 0.25: 1.6x); scanned on/off 13.4 against
    # M/2 = 8 (1.68x)
    assert contrast["off_pixels"] > 3000 and contrast["on_pixels"] > 3000
    assert abs(contrast["off_plane_residual"]) <= 0.10
    assert contrast["differential_gain"] >= 1.25
    assert scanned["scanned_on_over_off"] >= scanned["projectors"] / 2
    # three passes extract every pixel the camera sees, margins included (one pass: 43.75 %,
    # the 2 px margins of 16 px tiles); issue 20 asks for <= 1 %
    assert scanned["scanned_without_value"] <= 0.01


def test_plant_holdout_matte_matches_the_visible_screen(reports):
    figures = reports("plant")["figures"]
    # measured over seed offsets 0-2 (scripts/threshold-figures; camera 9): IoU 0.957-0.975, so
    # >= 0.93 (on 1 - IoU: 0.043 against 0.07, 1.63x; was 0.95, 1.16x)
    assert figures["plant_matte_iou"] >= 0.93
    # Loading the matte back lights the screen and leaves the leaves dark (paper figure 10):
    # measured 2.50-2.82 (on the contrast over 1: 1.50 against 0.8, 1.88x; was 2.0, 1.50x) and
    # 0.093-0.116 (4.3x)
    assert figures["matte"]["lit_holdout_on_target_over_elsewhere"] > 1.8
    assert figures["matte"]["lit_inverse_on_target_over_elsewhere"] < 0.5


def test_soldier_confocal_plus_sap_makes_the_plant_vanish(reports):
    corr = reports("soldier")["figures"]["soldier_correlation"]
    assert corr["confocal_sap"] > corr["sap"]
    assert corr["confocal_sap"] > corr["confocal"]


def test_murky_legibility_follows_figure_11(reports):
    """Each row of the paper's figure 11 reads better than the one above it, except that its
    scanned (c) and coded (d) rows were shot in different tanks: in one tank the two confocal
    images are equally legible. Scanned lights one tile at a time (less backscatter, one noisy
    sample per pixel), coded half the tiles (more backscatter, averaged over the trials); which
    wins is a coin toss: coded - scanned measured -0.012..+0.012 (seeds 0-2 on each of the rig's
    two equally central cameras, 9 and 10: BLAS kernels used to pick either), so
    |coded - scanned| <= 0.02 (1.6x). The steps between rows are 0.09-0.20 (side-lit 0.20, SAI
    0.39-0.40, confocal 0.49-0.54, coded + SAP 0.74), and each must be >= 0.05 (1.8x under the
    smallest)."""
    scores = reports("murky")["figures"]["legibility"]
    side, sai = scores["side_lit"], scores["synthetic_aperture_illumination"]
    scanned, coded, sap = scores["scanned_confocal"], scores["coded_confocal"], scores["coded_confocal_sap"]
    assert sai - side >= 0.05, scores
    assert min(scanned, coded) - sai >= 0.05, scores
    assert sap - max(scanned, coded) >= 0.05, scores
    assert abs(coded - scanned) <= 0.02, scores


def test_relief_cross_sections_have_the_predicted_band(reports):
    bands = reports("relief")["figures"]["cross_sections"]
    assert len(bands) == 3
    for band in bands:
        # measured 8.4-11.6 % off the prediction at the suite's draw: 25 % is 2.15x
        assert band["measured_fwhm_mm"] == pytest.approx(band["predicted_fwhm_mm"], rel=0.25), band


def test_demo_writes_the_contact_sheet_and_report(reports):
    # the blocks run the other tests read (``sac demo --out`` calls the same run_demo; the
    # README test runs the command itself, exit code and files)
    folder = reports.folder("blocks")
    report = json.loads((folder / "report.json").read_text())
    assert report["scene"] == "blocks" and "contrast" in report["figures"]
    for name in ("contact-sheet.png", "floodlit-one-view.png", "SAP.png", "confocal-normalized.tif",
                 "confocal-plus-SAP.png", "holdout-matte.png", "lit-by-holdout.png", "direct.png"):
        assert (folder / name).is_file(), name


def test_a_ratio_with_nothing_elsewhere_is_not_a_number_of_nothing():
    """The screen scene fills the view: 'on target over elsewhere' has no elsewhere, so the
    report says null (it printed numpy's 'Mean of empty slice' and NaN before)."""
    import warnings

    from engine.demo.run import _ratio_inside

    image = np.arange(16, dtype=float).reshape(4, 4) + 1
    valid = np.ones((4, 4), bool)
    inside = np.zeros((4, 4), bool)
    inside[:2] = True
    assert _ratio_inside(image, inside, valid) == np.mean(image[:2]) / np.mean(image[2:])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _ratio_inside(image, valid, valid) is None
        assert _ratio_inside(image, ~valid, valid) is None

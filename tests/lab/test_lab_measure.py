"""Levels, readouts and measurements of the lab's image views, against numpy and geometry."""

import numpy as np
import pytest

from engine.errors import SacError
from engine.lab.levels import auto_levels, clipped_fraction
from engine.lab.measure import line_profile, profile_in_units, readout, roi_stats, scale_bar_mm
from engine.lab.patterns import PatternSettings, metric_rows, pattern_summary
from engine.lab.results import contact_sheet


def test_auto_levels_are_percentiles_of_the_finite_pixels():
    rng = np.random.default_rng(1)
    image = rng.normal(1000, 50, (2048, 3072)).astype(np.float32)
    image[:10] = np.nan
    lo, hi = auto_levels(image)
    exact = np.nanpercentile(image, [0.5, 99.5])
    # A 65k-pixel strided sample: within a fraction of the spread of the exact percentiles.
    assert abs(lo - exact[0]) < 3 and abs(hi - exact[1]) < 3
    below, above = clipped_fraction(image, lo, hi)
    assert below == pytest.approx(0.005, abs=0.002) and above == pytest.approx(0.005, abs=0.002)
    assert auto_levels(np.full((4, 4), np.nan)) == (0.0, 1.0)
    lo, hi = auto_levels(np.full((4, 4), 7.0))
    assert lo == 7.0 and hi > 7.0


def test_dark_frame_levels_then_a_lit_frame_are_not_clipped():
    dark = np.full((64, 64), 12, np.uint16)
    lit = np.linspace(0, 4000, 64 * 64).reshape(64, 64).astype(np.uint16)
    lo, hi = auto_levels(lit)
    # by construction: the levels are the 0.5 / 99.5 percentiles (AUTO_PERCENTILES); a dark frame's levels clip most of a lit ramp
    assert clipped_fraction(lit, *auto_levels(dark))[1] > 0.9  # the stale levels would lie
    # clips 0.5 % at each end: the 1 % limit holds exactly, not a measured figure
    assert clipped_fraction(lit, lo, hi)[1] <= 0.01


def test_readout_roi_and_profile():
    image = np.arange(12.0).reshape(3, 4)
    assert readout(image, 1.7, 2.2, px_mm=0.5) == "row 1, col 2 (0.50, 1.00 mm): 6"
    assert readout(image, -0.1, 0) is None and readout(image, 0, 4.0) is None
    # A strided image: the cursor in original pixels, the sampled pixel named and read.
    assert readout(image, 5.0, 7.9, step=2) == "row 4, col 6: 11"
    image = np.random.default_rng(2).random((50, 60))
    image[10, 10] = np.nan
    stats = roi_stats(image, (5, 20), (8, 30))
    patch = image[5:20, 8:30]
    assert stats.count == np.isfinite(patch).sum()
    assert stats.mean == pytest.approx(np.nanmean(patch))
    assert stats.std == pytest.approx(np.nanstd(patch))
    assert stats.contrast == pytest.approx(np.nanstd(patch) / np.nanmean(patch))
    with pytest.raises(SacError, match="no valid pixel"):
        roi_stats(image, (100, 120), (0, 5))
    ramp = np.add.outer(np.arange(20.0), 10 * np.arange(30.0))  # r + 10 c
    d, v = line_profile(ramp, (2, 3), (12, 3))
    np.testing.assert_allclose(d, np.arange(11.0))
    np.testing.assert_allclose(v, 2 + np.arange(11.0) + 30)
    d, v = line_profile(ramp, (0, 0), (6, 8))  # length 10
    np.testing.assert_allclose(v, (0.6 + 8.0) * np.linspace(0, 10, 11))
    # in mm on the reference plane (0.2 mm a pixel): 10 px long, mean 8.6 * 5 = 43
    distance, unit, text = profile_in_units(d, v, px_mm=0.2)
    np.testing.assert_allclose(distance, 0.2 * d)
    assert unit == "mm" and text == "line 2.00 mm, mean 43"
    v[0] = np.nan  # left out of the mean: (8.6 * 55 - 0) / 10
    assert profile_in_units(d, v)[1:] == ("px", "line 10.00 px, mean 47.3")
    assert scale_bar_mm(256, 0.5) == 20.0 and scale_bar_mm(1000, 0.01) == 2.0


def test_contact_sheet_tiles_every_image_with_its_levels():
    images = {"a": np.zeros((10, 20), np.float32), "b": np.full((20, 10), 5.0, np.float32),
              "c": np.ones((8, 8), np.float32)}
    sheet = contact_sheet(images, tile_px=40, levels={"a": (0, 1), "b": (0, 10), "c": (0, 1)})
    label = 36  # the name, then the levels it is shown with (issue 23: the range was unprinted)
    assert sheet.shape == (2 * (40 + label), 2 * 40) and sheet.dtype == np.uint8
    assert sheet[label + 30, 40 + 10] == 128 or sheet[label + 30, 40 + 10] == 127  # b at mid level
    assert sheet[40 + 2 * label + 20, 20] == 255  # c at its white level
    with pytest.raises(SacError):
        contact_sheet({})


def test_metric_rows_flag_what_is_out_of_range():
    settings = PatternSettings(family="permuted", trials=2, tile_px=16, margin_px=2)
    rows = {label: (value, bad, tip) for label, value, bad, tip in
            metric_rows(pattern_summary(settings.build((128, 128))), settings)}
    # Two trials at fill 1/2: one complementary set on one grid offset, so each pixel is
    # extracted once, or never in the margins (flagged), fewer than 4 times everywhere.
    assert rows["least extractions per pixel"][:2] == ("0", True)
    assert rows["pixels in fewer than 4 trials"][1] is True
    assert all(tip for _, _, tip in rows.values())


def test_the_contact_sheets_scale_bar_reads_on_a_white_panel():
    # A white panel (a matte, a lit screen) under a white bar and label hid them: the bar and
    # its label sit on a black box. Measured on the 24 x 50 px corner under them: dark 0.65 of
    # it with the box, 0.07 without (the old label's outline); white 0.29 (bar and text).
    from engine.colour_bar import LABEL_PX

    sheet = contact_sheet({"white": np.ones((100, 100), np.float32)}, tile_px=100,
                          levels={"white": (0, 1)}, ref_px_mm=0.5)
    corner = sheet[LABEL_PX + 100 - 24:LABEL_PX + 100, 0:50]
    # measured (no draw): the box 0.65 (without it 0.07): > 0.4 is 1.6x; the bar and its label 0.29 (2.9x)
    assert (corner < 64).mean() > 0.4
    assert (corner > 200).mean() > 0.1

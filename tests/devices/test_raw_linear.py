"""Linear RAW decoding on the real files in ../shared/data: levels respected, scanner NEF refused."""

import numpy as np
import pytest
import rawpy

from engine.devices.raw_linear import decode_raw_linear, decode_raw_linear_with_levels
from engine.errors import SacError

BAYER_FILES = ["raw-kodak-dc50/RAW_KODAK_DC50.KDC", "raw-blackmagic-dng/Blackmagic.dng",
               "raw-tinydng-colorchart/colorchart.dng"]
NEF = "raw-nikon-coolscan-nef/Nikon_uncompressed.nef"


def _mosaic(path):
    with rawpy.imread(str(path)) as raw:
        return (raw.raw_image_visible.astype(np.float64), np.asarray(raw.raw_pattern),
                raw.color_desc.decode(), list(raw.black_level_per_channel), raw.white_level)


@pytest.mark.parametrize("name", BAYER_FILES)
def test_green_image_is_the_normalised_mean_of_the_two_green_sites(shared_data, name):
    mosaic, pattern, desc, black, white = _mosaic(shared_data / name)
    green, levels = decode_raw_linear_with_levels(shared_data / name, mode="green")
    assert green.dtype == np.float32
    assert green.shape == (mosaic.shape[0] // 2, mosaic.shape[1] // 2)
    assert levels["white_level"] == white and levels["black_level_per_channel"] == black
    # Expected value written out site by site from the file's own pattern and levels.
    sites = [(r, c) for r in range(2) for c in range(2) if desc[pattern[r, c]] == "G"]
    assert len(sites) == 2
    rng = np.random.default_rng(1)
    rows = rng.integers(0, green.shape[0], 500)
    cols = rng.integers(0, green.shape[1], 500)
    expected = np.zeros(500)
    for r, c in sites:
        b = black[pattern[r, c]]
        expected += (mosaic[2 * rows + r, 2 * cols + c] - b) / (white - b) / 2
    # the same arithmetic in float32: rounding only, by construction
    np.testing.assert_allclose(green[rows, cols], expected, atol=1e-6)
    # Levels: the darkest green site sits near the black level -> ~0, nothing exceeds white.
    assert green.max() <= 1.0 and abs(float(green.min())) < 0.02


def test_black_maps_to_zero_and_white_to_one(shared_data):
    # Kodak: black 0, white 16383, some sites saturated at exactly 16383: at a site of colour
    # ch the demosaiced channel ch is the site itself, so it must read 1.
    path = shared_data / "raw-kodak-dc50/RAW_KODAK_DC50.KDC"
    mosaic, pattern, desc, black, white = _mosaic(path)
    rgb = decode_raw_linear(path, mode="demosaic")
    colour = np.tile(pattern, (mosaic.shape[0] // 2, mosaic.shape[1] // 2))
    channel = np.array(["RGB".index(ch) for ch in desc])[colour]
    saturated = mosaic == white
    assert saturated.sum() > 0
    rr, cc = np.nonzero(saturated)
    # saturated sites decode to 1 exactly up to float32 rounding (by construction)
    np.testing.assert_allclose(rgb[rr, cc, channel[rr, cc]], 1.0, atol=2e-5)
    # Colour chart DNG: pedestal of 2056; sites at or below it decode to 0 (postprocess clips).
    path = shared_data / "raw-tinydng-colorchart/colorchart.dng"
    mosaic, pattern, desc, black, white = _mosaic(path)
    green = decode_raw_linear(path, mode="green")
    cell = np.asarray(mosaic[: green.shape[0] * 2, : green.shape[1] * 2])
    at_black = (cell[0::2, 1::2] == black[1]) & (cell[1::2, 0::2] == black[3])
    if at_black.any():
        # at the black level: 0 up to float32 rounding (by construction)
        np.testing.assert_allclose(green[at_black], 0.0, atol=1e-7)
    assert np.all(decode_raw_linear(path, mode="green", clip=True) >= 0.0)


@pytest.mark.parametrize("name", ["raw-kodak-dc50/RAW_KODAK_DC50.KDC",
                                  "raw-tinydng-colorchart/colorchart.dng"])
def test_demosaic_agrees_with_green_sites_and_rawpy_linear_output(shared_data, name):
    path = shared_data / name
    mosaic, pattern, desc, black, white = _mosaic(path)
    rgb = decode_raw_linear(path, mode="demosaic")
    assert rgb.shape == (*mosaic.shape, 3) and rgb.dtype == np.float32
    # At a green site the demosaiced green is the site itself: the levels of both modes agree
    # (this catches LibRaw lowering the white level to the data maximum, a 1.29x error here).
    colour = np.tile(pattern, (mosaic.shape[0] // 2 + 1, mosaic.shape[1] // 2 + 1))
    colour = colour[: mosaic.shape[0], : mosaic.shape[1]]
    g = np.isin(colour, [i for i, ch in enumerate(desc) if ch == "G"])
    b = np.asarray(black, float)[colour]
    site = np.clip((mosaic - b) / (white - b), 0, 1)
    # the demosaic keeps its sites' own values: float32 rounding only (by construction)
    np.testing.assert_allclose(rgb[..., 1][g], site[g], atol=2e-5)
    # Half-size green vs the demosaiced green averaged over the same green sites.
    green = decode_raw_linear(path, mode="green", clip=True)
    h, w = green.shape
    masked = np.where(g, rgb[..., 1], 0)[: 2 * h, : 2 * w]
    pooled = masked.reshape(h, 2, w, 2).sum(axis=(1, 3)) / 2
    lit = green > 0.02  # where no site is below black, clipping before or after pooling agrees
    np.testing.assert_allclose(pooled[lit], green[lit], atol=3e-5)
    # rawpy's own linear output (default sRGB) is the same signal up to its colour matrix:
    # brightness of the green channel agrees in aggregate.
    with rawpy.imread(str(path)) as raw:
        ref = raw.postprocess(gamma=(1, 1), no_auto_bright=True, output_bps=16, user_flip=0,
                              adjust_maximum_thr=0.0).astype(np.float64) / 65535
    corr = np.corrcoef(ref[..., 1].ravel()[::7], rgb[..., 1].ravel()[::7])[0, 1]
    assert corr > 0.95


def test_scanner_nef_is_refused_with_a_clear_message(shared_data):
    for mode in ("green", "demosaic"):
        with pytest.raises(SacError, match="not a Bayer mosaic"):
            decode_raw_linear(shared_data / NEF, mode=mode)


def test_bad_arguments(shared_data, tmp_path):
    with pytest.raises(SacError, match="mode="):
        decode_raw_linear(shared_data / BAYER_FILES[0], mode="grey")
    with pytest.raises(SacError, match="does not exist"):
        decode_raw_linear(tmp_path / "none.dng")
    junk = tmp_path / "junk.dng"
    junk.write_bytes(b"not a raw file" * 100)
    with pytest.raises(SacError, match="could not be read"):
        decode_raw_linear(junk)


def test_a_filters_code_rawpy_cannot_express_is_one_line():
    # A damaged KDC header made LibRaw report filters 97, for which rawpy's raw_pattern raises
    # NotImplementedError (a traceback in CI's fuzzer; LibRaw's answer on that file varies
    # between runs, so the case is stubbed here rather than replayed).
    import rawpy

    from engine.devices.raw_linear import _flat_mosaic

    class FiltersNinetySeven:
        raw_type = rawpy.RawType.Flat

        @property
        def raw_pattern(self):
            raise NotImplementedError("filters: 97")

    with pytest.raises(SacError, match="capture.kdc is not a Bayer mosaic"):
        _flat_mosaic(FiltersNinetySeven(), "capture.kdc")

"""Synthetic aperture photography: combining rules, seeing through an occluder and onto it."""

import numpy as np
import pytest

from engine.errors import SacError
from engine.recon.estimate import Estimate
from engine.recon.handmade import grid_calibration
from engine.recon.sap import combine_views, confocal_sap, selection_network, sorting_network


def _reference(views, valid, method, trim):
    """Per-pixel loop: the definition of each rule."""
    V, rows, cols = views.shape
    out = np.zeros((rows, cols))
    for r in range(rows):
        for c in range(cols):
            vals = np.sort(views[valid[:, r, c], r, c])
            if vals.size == 0:
                continue
            if method == "mean":
                out[r, c] = vals.mean()
            elif method == "median":
                out[r, c] = np.median(vals)
            else:
                t = int(np.floor(vals.size * trim))
                out[r, c] = vals[t:vals.size - t].mean()
    return out


@pytest.mark.parametrize("V", [1, 2, 5, 8, 13, 16])
def test_sorting_network_sorts_every_0_1_input(V):
    """Zero-one principle: a comparator network sorts everything iff it sorts all 0/1 inputs."""
    bits = ((np.arange(2 ** V)[:, None] >> np.arange(V)) & 1).astype(np.int8)
    wires = [bits[:, v].copy() for v in range(V)]
    for a, b in sorting_network(V):
        wires[a], wires[b] = np.minimum(wires[a], wires[b]), np.maximum(wires[a], wires[b])
    out = np.stack(wires, axis=1)
    assert (np.diff(out, axis=1) >= 0).all()


@pytest.mark.parametrize("method", ["mean", "median", "trimmed"])
@pytest.mark.parametrize("V", [3, 8, 16, 17])
def test_combining_rules_match_their_definition(method, V):
    rng = np.random.default_rng(V)
    views = rng.normal(size=(V, 12, 15)).astype(np.float32)
    valid = rng.random(views.shape) < 0.75
    valid[:, 0, 0] = False  # a pixel no view sees
    for mask in (None, valid):
        got = combine_views(views, valid=mask, method=method, trim_fraction=0.2)
        ref = _reference(views, np.ones(views.shape, bool) if mask is None else mask, method, 0.2)
        # the same order statistics written out with numpy: float32 rounding only, by construction
        np.testing.assert_allclose(got.image, ref, atol=1e-5)
    assert not got.valid[0, 0]
    np.testing.assert_array_equal(got.valid, valid.any(axis=0))
    # all valid: the median equals numpy's
    if method == "median":
        # numpy's median of the same views: float32 rounding only, by construction
        np.testing.assert_allclose(combine_views(views, method="median").image,
                                   np.median(views, axis=0), atol=1e-6)


def test_median_network_is_pruned():
    assert len(selection_network(16, (7, 8))) < len(sorting_network(16))


PAD = 40


def _occluded_scene(cal, depth_mm, *, seed=0):
    """A textured background on the reference plane behind random leaves at ``depth_mm``."""
    rows, cols = cal.ref_shape_rc
    rng = np.random.default_rng(seed)
    cc, rr = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    background = 0.5 + 0.3 * np.sin(cc / 6.0) * np.cos(rr / 9.0)
    leaves = np.zeros((rows + 2 * PAD, cols + 2 * PAD), bool)
    for r0, c0 in zip(rng.integers(0, rows + 2 * PAD, 450), rng.integers(0, cols + 2 * PAD, 450)):
        leaves[r0:r0 + 5, c0:c0 + 5] = True   # about 30% of the occluder plane covered
    shifts = np.array([cal.parallax_shift_px(c, depth_mm) for c in cal.cameras])
    views = []
    for s in shifts:
        # the occluder's plane point y is seen at y + shift in view k
        occ = leaves[np.rint(rr - s[1]).astype(int) + PAD, np.rint(cc - s[0]).astype(int) + PAD]
        views.append(np.where(occ, 0.05, background))
    return np.array(views, np.float32), background, leaves[PAD:-PAD, PAD:-PAD], shifts


def test_sap_sees_through_an_occluder_and_refocuses_onto_it():
    cal = grid_calibration(grid_rc=(4, 4), ref_shape_rc=(80, 120), camera_region_rc=(90, 140))
    views, background, leaves, shifts = _occluded_scene(cal, 100.0)
    # the scene, no draw: leaves cover 0.2825, 0.15-0.45 is 1.9x / 1.6x (was 0.2-0.4: 1.41x /
    # 1.42x); shifts 20 px of the 40 px pad (2x)
    assert 0.15 < leaves.mean() < 0.45 and np.abs(shifts).max() < PAD
    images = {"single": views[5], "mean": combine_views(views, method="mean").image,
              "trimmed": combine_views(views, method="trimmed", trim_fraction=0.3).image,
              "median": combine_views(views, method="median").image}
    err = {name: np.abs(img - background).mean() for name, img in images.items()}
    ncc = {name: np.corrcoef(img.ravel(), background.ravel())[0, 1] for name, img in images.items()}
    # the mean only spreads the occluder (same mean error, higher correlation); robust rules
    # reject it
    assert err["median"] < 0.5 * err["trimmed"] and err["trimmed"] < 0.6 * err["mean"]
    assert ncc["single"] < 0.5 < 0.8 < ncc["mean"]
    # the median is exact wherever fewer than half of the views are occluded
    occluded = (views < 0.06).sum(axis=0)
    few = occluded < 8
    assert few.mean() > 0.85
    np.testing.assert_allclose(images["median"][few], background[few], atol=1e-6)
    # refocused to the occluder's depth the leaves line up: sharp and dark where they are (the
    # views here are synthetic reference-plane images, so the refocus is the plane + parallax
    # shift of each, written out; the engine refocuses camera frames through the plane's
    # homographies, sap_at_plane)
    import cv2

    rows, cols = background.shape
    aligned = np.stack([cv2.warpAffine(v, np.array([[1.0, 0, s[0]], [0, 1.0, s[1]]]), (cols, rows),
                                       flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                       borderMode=cv2.BORDER_REPLICATE) for v, s in zip(views, shifts)])
    at_leaves = combine_views(aligned, method="median")
    reach = int(np.ceil(np.abs(shifts).max())) + 1   # no view samples its replicated border here
    seen = np.zeros_like(leaves)
    seen[reach:-reach, reach:-reach] = True
    assert at_leaves.image[leaves & seen].mean() < 0.1  # measured 0.050 (2x)
    focal = combine_views(views, method="median").image
    assert focal[leaves].mean() > 0.3  # at the reference plane the leaves are gone: measured 0.48


def test_confocal_sap_respects_per_view_validity():
    img = np.stack([np.full((4, 5), 1.0), np.full((4, 5), 3.0), np.full((4, 5), 100.0)]).astype(np.float32)
    valid = np.ones(img.shape, bool)
    valid[2] = False
    sat = np.zeros(img.shape, bool)
    sat[2, 1, 1] = True
    out = confocal_sap(Estimate(img, valid, sat), method="mean")
    np.testing.assert_allclose(out.image, 2.0)
    assert out.saturated[1, 1] and out.saturated.sum() == 1


def test_bad_sap_input():
    with pytest.raises(SacError, match="method"):
        combine_views(np.zeros((2, 3, 3)), method="mode")
    with pytest.raises(SacError, match="valid has shape"):
        combine_views(np.zeros((2, 3, 3)), valid=np.ones((2, 3, 4), bool))
    with pytest.raises(SacError, match="trim_fraction"):
        combine_views(np.zeros((2, 3, 3)), method="trimmed", trim_fraction=0.5)

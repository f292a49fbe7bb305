"""``sac sweep`` on the simulated demo bench: a plane tilted 30 degrees about the row axis,
so its depth runs linearly across the columns (about -21 to +20 mm), over a strip that leaves
the top and bottom of the field empty (the light trap). The sweep covers -24..6 mm in 3 mm
steps, so the plane's near part has no surface in the swept range.

Ground truth is the depth seen from the aperture centre: ``Calibration.at_depth`` keeps the
reference viewpoint fixed, so the refocused plane's reference pixel x lies on the ray from the
aperture centre through x (the central camera is 1.4 mm of depth off that ray on this plane).
"""

import json

import cv2
import numpy as np
import pytest

from engine.cli.main import main
from engine.demo.hotspot import full_width_half_max, tile_fraction
from engine.sessions.reader import open_session
from engine.sim.load import make_renderer
from engine.sim.truth import calibration_from_truth, ground_truth
from engine.sweep.reconstruct import session_cross_sections
from engine.sweep.stack import read_stack, write_stack

LO, HI, STEP = -24.0, 6.0, 3.0
DEPTHS = np.arange(LO, HI + 1e-9, STEP)
TILE, MARGIN, TRIALS, SEED = 16, 2, 8, 1
SCENE = {"schema": "sac-scene", "schema_version": 1, "name": "tilted",
         "description": "a plane tilted 30 degrees, 56 mm high: depth linear across the columns",
         "objects": [{"type": "plane", "name": "slab", "center_mm": [0, 0, 0], "size_mm": [56, 200],
                      "tilt_deg": [30, 0], "texture": {"kind": "wood", "seed": 2}, "role": "target"}],
         "target": "slab"}
# The fixed grid: with 8 trials a shifted grid extracts each pixel about 2.3 times instead of
# 4 (inner pixels) and 0 (margins), so its depth map is complete but noisier than these bounds.
ARGS = ["--rig", "demo", "--pattern", "pseudo-random", "--tile-px", str(TILE), "--margin-px",
        str(MARGIN), "--seed", str(SEED), "--grid-offsets", "fixed", "--quiet"]


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "tilted.json"
    path.write_text(json.dumps(SCENE))
    return path


@pytest.fixture(scope="module")
def sweep(tmp_path_factory, scene_path):
    out = tmp_path_factory.mktemp("sweep") / "out"
    assert main(["sweep", *ARGS, "--scene", str(scene_path), f"--depths={LO:g}:{HI:g}:{STEP:g}",
                 "--trials", str(TRIALS), "--out", str(out)]) == 0
    renderer = make_renderer("demo", str(scene_path), seed=SEED)
    truth = ground_truth(renderer).depth_mm
    report = json.loads((out / "sweep.json").read_text())
    depth = cv2.imread(str(out / "depth-map.tif"), cv2.IMREAD_UNCHANGED)
    confidence = cv2.imread(str(out / "confidence.tif"), cv2.IMREAD_UNCHANGED)
    # what the central camera's view, rectified at each swept focal plane, shows: it looks past
    # the aperture centre's ray by up to ~19 px at the strip's edges (0.44 px per mm of depth
    # between surface and focal plane), so "no surface" is judged from its rays, not the centre's
    seen = np.zeros(truth.shape, bool)
    for focal_depth in DEPTHS:
        seen |= np.isfinite(ground_truth(renderer, camera=report["camera"],
                                         focal_depth_mm=float(focal_depth)).depth_mm)
    return dict(out=out, truth=truth, report=report, depth=depth, confidence=confidence,
                calibration=calibration_from_truth(renderer.rig), seen_by_camera=seen)


def test_the_scene_spans_the_sweep_and_beyond(sweep):
    truth = sweep["truth"]
    assert np.nanmin(truth) < LO + STEP and np.nanmax(truth) > HI + 10  # near part out of range
    assert 0.2 < np.isnan(truth).mean() < 0.4                         # empty top and bottom


def test_depth_map_matches_the_true_depth_on_confident_pixels(sweep):
    """Tolerances, from the spread measured over seeds 1-6 on camera 9 and seeds 1-3 on camera
    10 (the rig's two equally central cameras: BLAS kernels used to pick either; see
    tests/calib/test_central_camera.py), each limit >= 1.5x the worst figure:

    - median error 0.60-0.67 mm, limit 1.05 mm (0.35 STEP); 90th percentile 1.31-1.53 mm,
      limit 2.4 mm. Noise, not geometry, sets these (8 trials: each pixel extracted ~4 times per
      depth, over a band 4 steps wide), so they are not STEP / 4 and STEP / 2: those held on
      camera 10 (1.37 mm) and tipped over on camera 9 (1.52 mm).
    - the parabola's gain over the peak sample alone, on the same pixels: median error 0.69-0.77
      of the argmax depth's (0.87 mm), limit 0.9 (no sub-step interpolation gives 1.0; a
      noise-free sampled peak gives a uniform error with median STEP / 4 = 0.75 mm);
    - 99th percentile 2.0-2.5 mm, limit FWHM / 2 = 6.4 mm: a pixel off by more would have its
      peak outside the band;
    - median signed error -0.10..+0.03 mm, limit STEP / 10 (no bias);
    - confident fraction 0.94-0.97, limit 0.9 (the missing share 0.03-0.06 against 0.1).
    """
    truth, depth, conf = sweep["truth"], sweep["depth"], sweep["confidence"]
    fwhm = sweep["report"]["band"]["predicted_fwhm_mm"]
    in_range = np.isfinite(truth) & (truth > LO + STEP) & (truth < HI - STEP)
    confident = in_range & np.isfinite(depth)
    assert confident.sum() / in_range.sum() > 0.9
    assert np.all(conf[confident] >= sweep["report"]["depth_map"]["min_confidence"])
    err = np.abs(depth[confident] - truth[confident])
    assert np.median(err) <= 0.35 * STEP, np.median(err)
    assert np.percentile(err, 90) <= 2.4, np.percentile(err, 90)
    assert np.percentile(err, 99) <= fwhm / 2, np.percentile(err, 99)
    assert abs(np.median(depth[confident] - truth[confident])) < STEP / 10  # no bias
    stack = read_stack(sweep["out"] / "stack.tif")
    peak_sample = DEPTHS[np.argmax(np.where(np.isfinite(stack), stack, -np.inf), axis=0)]
    sample_err = np.abs(peak_sample[confident] - truth[confident])
    assert np.median(err) <= 0.9 * np.median(sample_err), (np.median(err), np.median(sample_err))


def test_confidence_is_low_where_no_surface_is_in_the_swept_range(sweep):
    """``beyond``: surfaces more than half a band past the sweep's end get a depth in 0.1-2.7%
    of pixels (seeds 1-6 on camera 9, 1-3 on camera 10), limit 5%; their mean confidence is
    0.04-0.10 of the in-range mean, limit 0.25. ``nothing``: 3 px (the camera and projector
    blur, 0.6 and 0.5 px, five times over) inside the part that the central camera sees empty at every swept depth:
    its floodlit view is dark there, so C / F is NaN and the confidence 0 by construction
    (``peak_depth``: an incomplete profile has none). The aperture centre's empty part is not
    that: the camera sees the strip there (up to 0.41 confidence on 3 px, seed 2)."""
    truth, depth, conf = sweep["truth"], sweep["depth"], sweep["confidence"]
    fwhm = sweep["report"]["band"]["predicted_fwhm_mm"]
    in_range = np.isfinite(truth) & (truth > LO + STEP) & (truth < HI - STEP)
    beyond = np.isfinite(truth) & (truth > HI + fwhm / 2)
    nothing = cv2.erode((~sweep["seen_by_camera"]).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    assert beyond.sum() > 5000 and nothing.sum() > 10000
    assert np.mean(conf[beyond]) < 0.25 * np.mean(conf[in_range])
    assert np.mean(np.isfinite(depth[beyond])) < 0.05
    stack = read_stack(sweep["out"] / "stack.tif")
    assert np.all(np.any(np.isnan(stack[:, nothing]), axis=0))  # dark at some depth: no profile
    assert np.all(conf[nothing] == 0) and np.all(np.isnan(depth[nothing]))


def test_band_fwhm_matches_the_prediction_from_the_rig_geometry(sweep):
    band, cal = sweep["report"]["band"], sweep["calibration"]
    cam = cal.central_camera()
    assert sweep["report"]["camera"] == cam
    # the prediction is the design note's q(d) of the central camera (tile_fraction)
    offsets = np.linspace(-40, 40, 801)
    q = tile_fraction(cal, cam, offsets, tile_px=TILE, margin_px=MARGIN,
                      focal_depth_mm=float(np.median(DEPTHS)))
    assert band["predicted_fwhm_mm"] == pytest.approx(full_width_half_max(offsets, q), rel=0.01)
    assert band["measured_fwhm_mm"] == pytest.approx(band["predicted_fwhm_mm"], rel=0.25)
    # the same band measured against the true depth instead of the recovered one
    stack = read_stack(sweep["out"] / "stack.tif")
    truth = sweep["truth"]
    use = np.isfinite(truth) & (truth > LO + STEP) & (truth < HI - STEP) & np.all(np.isfinite(stack), 0)
    peak = np.max(stack[:, use], axis=0)
    offset = (DEPTHS[:, None] - truth[use][None]).ravel()
    value = (stack[:, use] / peak).ravel()
    centres = np.arange(-24, 24.01, 0.75)
    profile = [value[np.abs(offset - c) <= 0.375].mean() for c in centres]
    true_fwhm = full_width_half_max(centres, np.maximum(profile, 0))
    assert true_fwhm == pytest.approx(band["predicted_fwhm_mm"], rel=0.25)


def test_stack_is_a_multipage_float32_tiff_of_every_depths_cross_section(sweep):
    out, report = sweep["out"], sweep["report"]
    for name in ("stack.tif", "stack-sap.tif"):
        assert cv2.imcount(str(out / name)) == len(DEPTHS)
        ok, pages = cv2.imreadmulti(str(out / name), flags=cv2.IMREAD_UNCHANGED)
        assert ok and len(pages) == len(DEPTHS)
        assert all(p.dtype == np.float32 and p.shape == (256, 256) for p in pages)
    stack = read_stack(out / "stack.tif")
    sap = read_stack(out / "stack-sap.tif")
    # each page is its session reconstructed again from disk (to float32 rounding: the
    # threaded accumulation does not add in a fixed order)
    for k in (0, len(DEPTHS) // 2, len(DEPTHS) - 1):
        single, combined, params = session_cross_sections(out / report["sessions"][k])
        assert params["depth_mm"] == pytest.approx(DEPTHS[k])
        np.testing.assert_allclose(stack[k], single, rtol=1e-6, atol=1e-9, equal_nan=True)
        np.testing.assert_allclose(sap[k], combined, rtol=1e-6, atol=1e-9, equal_nan=True)
        assert np.array_equal(np.isnan(stack[k]), np.isnan(single))
    # and the file holds exactly what was written, NaN and negative excursions included
    pages = stack.copy()
    pages[0, :3, :3] = [[np.nan, -1e-3, 1e30], [np.inf, 0.0, -0.0], [1e-38, 7.25, -2.5]]
    write_stack(sweep["out"] / "again.tif", pages)
    back = read_stack(sweep["out"] / "again.tif")
    assert back.dtype == np.float32 and back.shape == pages.shape
    assert np.array_equal(back.view(np.uint32), pages.view(np.uint32))
    (sweep["out"] / "again.tif").unlink()
    # physics: at each depth the response is highest where the plane crosses that depth
    truth = sweep["truth"]
    for k in range(1, len(DEPTHS) - 1):
        near = np.isfinite(truth) & (np.abs(truth - DEPTHS[k]) < 1.0)
        far = np.isfinite(truth) & (np.abs(truth - DEPTHS[k]) > 15.0)
        assert np.nanmean(stack[k][near]) > 4 * max(np.nanmean(stack[k][far]), 0.01), k


def test_every_depth_is_a_session_with_the_patterns_refocused_there(sweep):
    report = sweep["report"]
    assert report["depths_mm"] == pytest.approx(DEPTHS.tolist())
    frames = []
    for name, depth in zip(report["sessions"], DEPTHS):
        session = open_session(sweep["out"] / name)
        assert session.plan.focal_plane.depth_mm == pytest.approx(depth)
        assert session.plan.trials == TRIALS and session.plan.floodlit
        frames.append(session.manifest["plan"]["focal_plane"]["depth_mm"])
    assert frames == pytest.approx(DEPTHS.tolist())


def test_the_sweep_store_holds_the_stack_depth_map_and_confidence_at_physical_scale(sweep):
    """sweep.ome.zarr: the TIFFs' values bit for bit, z the focal depths, y and x the
    reference pixel (0 at the grid centre)."""
    from engine.omezarr.read import open_volume
    from engine.tiffio import read_tiff

    out, cal = sweep["out"], sweep["calibration"]
    volume = open_volume(out / sweep["report"]["outputs"]["volume"])
    assert volume.kind == "sweep" and volume.attrs["depths_mm"] == pytest.approx(DEPTHS.tolist())
    for name, tiff in (("", "stack.tif"), ("sap", "stack-sap.tif"),
                       ("depth-map", "depth-map.tif"), ("confidence", "confidence.tif")):
        image = volume.images[name]
        assert np.array_equal(image.read().view(np.uint32), read_tiff(out / tiff).view(np.uint32))
        assert image.scale[-2:] == (cal.ref_px_mm, cal.ref_px_mm)
        rows = cal.ref_shape_rc[0]
        assert image.translation[-2] == pytest.approx(-(rows - 1) / 2 * cal.ref_px_mm)
    assert volume.images[""].scale[0] == STEP and volume.images[""].translation[0] == LO

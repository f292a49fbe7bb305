"""The simulated bench against closed forms."""

import dataclasses

import cv2
import numpy as np
import pytest

from engine.sim.renderer import SimOptions
from engine.sim.load import make_renderer
from engine.sim.medium import path_in_tank
from engine.sim.sensor import SensorOptions, dn_to_electrons, electrons_to_dn
from engine.sim.truth import frame_from_ref

from .conftest import flood, region_only_frame, scene_doc, screen


def _electron_scale(rig):
    c = rig.spec.camera
    return c.electrons_per_s * c.exposure_s


def _centre_pixel_prediction(renderer, k, albedo):
    """Closed form for the centre pixel of camera k lit by projector k alone."""
    rig = renderer.rig
    cam = rig.cameras[k]
    row0, col0, rows, cols = cam.region_rc
    pixel = np.array([col0 + cols // 2, row0 + rows // 2], float)
    ray = cam.device.rays(pixel)
    origin = cam.device.center_mm
    obj = renderer.scene.objects[0]
    t, _ = obj.intersect(origin[None], ray[None])
    point = origin + t[0] * ray
    proj = rig.projectors[k].device
    to_proj = proj.center_mm - point
    dist = np.linalg.norm(to_proj)
    cos = abs(np.dot(obj.normal, to_proj / dist))
    ref_dist = np.linalg.norm(rig.reference.center_mm - proj.center_mm)
    refl = rig.spec.mirror_array.reflectivity
    irradiance = rig.spec.projector.power * refl * cos * (ref_dist / dist) ** 2
    return int(pixel[1]), int(pixel[0]), irradiance * albedo * refl * _electron_scale(rig)


@pytest.mark.parametrize("depth_mm", [0.0, -150.0, 80.0])
def test_inverse_square_falloff_and_cosine(demo_rig_geometry, depth_mm):
    renderer = make_renderer(demo_rig_geometry, scene_doc(screen(depth_mm, albedo=0.5, size=170)), options=SimOptions.idealised())
    for k in (0, 5, 15):
        r, c, expected = _centre_pixel_prediction(renderer, k, 0.5)
        got = renderer.expected_electrons(region_only_frame(demo_rig_geometry, k))[0, r, c]
        assert got == pytest.approx(expected, rel=0.01)


def test_focal_point_lit_by_all_projectors_is_m_times_one(ideal_screen_renderer):
    renderer = ideal_screen_renderer
    rig = renderer.rig
    singles = [renderer.expected_electrons(region_only_frame(rig, k)) for k in range(len(rig.projectors))]
    everything = renderer.expected_electrons(flood(rig))
    # Linearity: the flood is the sum of the single-projector frames (the frame-id card aside):
    # exact by construction of the linear renderer, up to float32 rounding of the sums
    card = np.zeros(everything.shape, bool)
    r0, c0, h, w = rig.frame_id["camera_rc"]
    card[0, r0:r0 + h, c0:c0 + w] = True
    assert np.allclose(np.sum(singles, axis=0)[~card], everything[~card], rtol=1e-4, atol=1e-2)
    # At the focal point, seen by camera 5, all M projectors deliver (nearly) equal light.
    cam = rig.cameras[5]
    centre = frame_from_ref(rig, cam) @ np.array([127.5, 127.5, 1.0])
    col, row = int(round(centre[0] / centre[2])), int(round(centre[1] / centre[2]))
    one = np.array([s[0, row, col] for s in singles])
    assert everything[0, row, col] == pytest.approx(one.sum(), rel=1e-4)  # float32 rounding, as above
    # an identity (sum = count x mean): float rounding only
    assert everything[0, row, col] == pytest.approx(len(one) * one.mean(), rel=1e-6)
    assert one.std() / one.mean() < 0.1  # equal shares within the falloff across the aperture
    assert everything[0, row, col] / one.max() > 0.9 * len(one)


def test_shadow_of_an_occluder_gets_nothing_from_that_projector(demo_rig_geometry):
    occluder = {"type": "plane", "name": "card", "center_mm": [0, 0, 40], "size_mm": [12, 12],
                "texture": {"kind": "constant", "albedo": 0.5}}
    renderer = make_renderer(demo_rig_geometry, scene_doc(screen(), occluder), options=SimOptions.idealised())
    screen_obj, card = renderer.scene.objects
    k = 3
    sources = renderer.virtual_sources(renderer.projector_light(region_only_frame(demo_rig_geometry, k)))
    irr = renderer.irradiance(sources)[0]
    points = screen_obj.texels()[0][renderer.texel_windows[0]]
    proj = demo_rig_geometry.projectors[k].device.center_mm
    dirs = proj - points
    dist = np.linalg.norm(dirs, axis=-1)
    t, _ = card.intersect(points, dirs / dist[..., None])
    shadowed = np.isfinite(t) & (t < dist)
    assert shadowed.sum() > 500
    interior = cv2.erode(shadowed.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    exterior = cv2.dilate(shadowed.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    assert np.all(irr[interior] == 0)  # exact by construction: a blocked ray carries no light
    lit = exterior & (irr > 0)
    assert lit.sum() > 1000
    # Another projector lights the same patch from another angle.
    other = renderer.irradiance(renderer.virtual_sources(renderer.projector_light(region_only_frame(demo_rig_geometry, 12))))[0]
    assert np.mean(other[interior] > 0) > 0.5


def _tank(sigma_s, sigma_a, ms=0.0):
    return {"sigma_s_per_mm": sigma_s, "sigma_a_per_mm": sigma_a, "g": 0.0,
            "depth_range_mm": [-20, 60], "half_width_mm": 70, "multiple_scattering": ms}


def test_medium_attenuates_direct_signal_over_both_legs(demo_rig_geometry):
    sigma = 0.004
    clear = make_renderer(demo_rig_geometry, scene_doc(screen()), options=SimOptions.idealised())
    murky = make_renderer(demo_rig_geometry, scene_doc(screen(), medium=_tank(0.0, sigma)), options=SimOptions.idealised())
    k = 6
    r, c, _ = _centre_pixel_prediction(clear, k, 0.85)
    frame = region_only_frame(demo_rig_geometry, k)
    ratio = murky.expected_electrons(frame)[0, r, c] / clear.expected_electrons(frame)[0, r, c]
    cam = demo_rig_geometry.cameras[k].device
    ray = cam.rays(np.array([c, r], float))
    t, _ = clear.scene.objects[0].intersect(cam.center_mm[None], ray[None])
    point = cam.center_mm + t[0] * ray
    legs = (path_in_tank(demo_rig_geometry.reference, murky.medium, point[None], demo_rig_geometry.projectors[k].device.center_mm)
            + path_in_tank(demo_rig_geometry.reference, murky.medium, point[None], cam.center_mm))[0]
    assert legs == pytest.approx(2 * 60 / abs(np.dot(ray, demo_rig_geometry.reference.normal)), rel=0.05)
    assert ratio == pytest.approx(np.exp(-sigma * legs), rel=0.01)


def test_backscatter_grows_with_the_scattering_coefficient(demo_rig_geometry):
    black = screen(albedo=0.0)
    levels = []
    for sigma_s in (0.002, 0.004, 0.008):
        renderer = make_renderer(demo_rig_geometry, scene_doc(black, medium=_tank(sigma_s, 0.0)),
                           options=SimOptions.idealised())
        levels.append(float(renderer.expected_electrons(flood(demo_rig_geometry))[0, 200:900, 200:900].mean()))
    assert 0 < levels[0] < levels[1] < levels[2]
    # Single scattering at low optical depth is nearly proportional to sigma_s.
    assert levels[1] / levels[0] == pytest.approx(2.0, rel=0.15)


def test_shot_noise_variance_equals_mean_in_electrons(demo_rig_geometry):
    spec = demo_rig_geometry.spec.camera
    rng = np.random.default_rng(1)
    for mean_e in (5.0, 400.0, 9000.0):
        e = np.full((200, 200), mean_e, np.float32)
        opts = SensorOptions(read_noise=False, quantize=False)
        measured = dn_to_electrons(electrons_to_dn(e, spec, rng, options=opts), spec)
        # Poisson statistics over 40 000 samples: at 5 e- the mean's standard error is 0.22 % and
        # the variance's 0.7 %, so 2 % and 5 % are 9 and 7 of them (less at higher means)
        assert measured.mean() == pytest.approx(mean_e, rel=0.02)
        assert measured.var() == pytest.approx(mean_e, rel=0.05)


def test_saturation_clips_at_full_well_and_bit_depth(ideal_screen_renderer):
    renderer = ideal_screen_renderer.with_options(shot_noise=True, read_noise=True, quantize=True)
    rig = renderer.rig
    top = (1 << rig.spec.camera.bit_depth) - 1
    bright = renderer.render(flood(rig), exposure_s=50.0)
    centre = bright[0, 330:560, 330:560]  # inside camera 5's view
    assert np.all(centre == top)
    assert bright.max() == top


def test_bayer_mosaic_recombines_to_the_colour_render(demo_rig_geometry):
    soldier = {"type": "plane", "name": "soldier", "center_mm": [0, 0, 0], "size_mm": [75, 75],
               "texture": {"kind": "soldier", "part": "body"}}
    options = dataclasses.replace(SimOptions.idealised(), colour=True)
    colour = make_renderer(demo_rig_geometry, scene_doc(screen(-5, albedo=0.3), soldier), options=options)
    frame = flood(demo_rig_geometry)
    rgb = colour.expected_electrons(frame)[0]
    mosaic = dn_to_electrons(colour.render(frame)[0], demo_rig_geometry.spec.camera)
    assert np.allclose(mosaic[0::2, 0::2], rgb[0::2, 0::2, 0], atol=1.0)
    assert np.allclose(mosaic[0::2, 1::2], rgb[0::2, 1::2, 1], atol=1.0)
    assert np.allclose(mosaic[1::2, 0::2], rgb[1::2, 0::2, 1], atol=1.0)
    assert np.allclose(mosaic[1::2, 1::2], rgb[1::2, 1::2, 2], atol=1.0)
    # A standard demosaic of the mosaic gives back the colour render in smooth areas.
    raw16 = np.clip(mosaic, 0, 65535).astype(np.uint16)
    # (OpenCV names Bayer codes from the second row and column: RGGB is its "BG".)
    demosaiced = cv2.cvtColor(raw16, cv2.COLOR_BayerBG2RGB).astype(np.float32)
    smooth = cv2.erode((cv2.Laplacian(rgb[..., 1], cv2.CV_32F, ksize=5) == 0).astype(np.uint8), np.ones((5, 5)))
    assert smooth.sum() > 10000
    error = np.abs(demosaiced - rgb)[smooth > 0]
    assert np.median(error) < 2.0 and np.percentile(error, 99) < 0.02 * rgb.max()
    assert not np.allclose(rgb[..., 0], rgb[..., 2])  # the soldier really is coloured

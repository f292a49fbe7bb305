"""The live images, however fast they are made, are bit for bit the design note's formulas
composed in the plainest way: every view's three class sums warped as one 3-channel image,
divided by the warped counts, the camera response applied, then the estimator, the validity
and the views' mean (the code before the issue 25 item 5 speed-ups did exactly this)."""

import cv2
import numpy as np
import pytest

from engine.live.camera_space import count_weights, plan_camera_space
from engine.live.images import live_images
from engine.live.window import LiveAccumulator
from engine.patterns.sequence import generate
from engine.recon import estimators
from engine.recon.handmade import grid_calibration


@pytest.fixture(scope="module")
def coaxial_rig():
    cal = grid_calibration(grid_rc=(2, 2), camera_region_rc=(150, 180), ref_shape_rc=(120, 144),
                           coaxial=True, seed=2)
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=6, tile_px=12, margin_px=2)
    rng = np.random.default_rng(4)
    shape = cal.camera_format.array_shape
    base = cv2.GaussianBlur(rng.random(shape[1:]).astype(np.float32), (0, 0), 3.0)
    base = 300 + 3000 * (base - base.min()) / np.ptp(base)
    frames = [np.clip(base + rng.normal(0, 40, base.shape), 0, 4095).astype(np.uint16)[None]
              for _ in range(15)]
    return cal, patterns, frames


def plain_images(live, *, estimator, response):
    """The plain composition (the oracle): what the images must equal bit for bit."""
    plan, S = live.plan, live.camera_sums()
    r = live.rectified()
    weights = count_weights(plan, {"n1": r["n1"], "n0": r["n0"]})
    rows, cols = plan.ref_shape_rc
    planes = {"E1": [], "E0": [], "Sa": []}
    for k, view in enumerate(plan.views):
        r0, c0, h, w = view.crop_rc
        stack = cv2.merge([S[n][view.physical_index, r0:r0 + h, c0:c0 + w] for n in ("S1", "S0", "Sa")])
        three = cv2.warpPerspective(stack, view.crop_from_ref, (cols, rows),
                                    flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_REPLICATE)
        planes["E1"].append(three[..., 0] * weights["inv_n1"][k])
        planes["E0"].append(three[..., 1] * weights["inv_n0"][k])
        planes["Sa"].append(three[..., 2])
    offset, gain = (np.float32(v) for v in response)
    E1, E0, Sa = (np.stack(planes[n]) for n in ("E1", "E0", "Sa"))
    E1, E0, Sa = E1 * gain + offset, E0 * gain + offset, Sa * gain + offset * np.float32(r["N"])
    sums = live.estimator_sums({**r, "E1": E1, "E0": E0, "Sa": Sa})
    ok = r["valid"] & ~r["saturated"]
    F = estimators.synthesized_floodlit(sums)
    s = estimators.nominal_share(sums, dtype=np.float32)
    if estimator == "differential":
        image = estimators.differential(sums, floodlit=F, share=s, dtype=np.float32)
        valid = ok & (sums.n1 > 0) & (sums.n0 > 0)
    else:
        image = estimators.normalized(sums, F, share=s, dtype=np.float32)
        valid = ok & (sums.n1 > 0)
    image = np.where(valid, image, np.float32(0))

    def mean(a, v):
        count = v.sum(axis=0)
        total = np.where(v, a, np.float32(0)).sum(axis=0, dtype=np.float32)
        return np.divide(total, count, out=np.zeros_like(total), where=count > 0)

    return {"E1": E1, "E0": E0, "views": image, "valid": valid, "confocal_sap": mean(image, valid),
            "sap": mean(F, ok), "saturated": r["saturated"]}


@pytest.mark.parametrize("sums", ["class", "pattern"])
def test_live_images_equal_the_plain_composition_bit_for_bit(coaxial_rig, sums):
    cal, patterns, frames = coaxial_rig
    response = (-0.0159, 0.000248)   # an affine response like the demo camera's
    plan = plan_camera_space(cal, patterns)
    live = LiveAccumulator(plan, window=12, fill_fraction=patterns.fill, response=response,
                           sums=sums)
    frames[9][0, 60:70, 80:95] = plan.saturation_level   # a saturated patch in the window
    for t, frame in enumerate(frames):
        live.add_trial(frame, t % len(patterns), keep=True)
    for estimator in ("differential", "normalized"):
        want = plain_images(live, estimator=estimator, response=response)
        # the oracle sees a saturated patch and mostly valid pixels (measured 0.998 valid)
        assert want["saturated"].any() and want["valid"].mean() > 0.5
        for sap in (True, False):
            got = live_images(live, estimator=estimator, sap=sap)
            r = live.rectified()
            for name in ("E1", "E0"):
                assert r[name].tobytes() == want[name].tobytes(), (estimator, name)
            assert got.views.image.tobytes() == want["views"].tobytes(), (estimator, sap)
            np.testing.assert_array_equal(got.views.valid, want["valid"])
            assert got.confocal_sap.image.tobytes() == want["confocal_sap"].tobytes()
            if sap:
                assert got.sap.image.tobytes() == want["sap"].tobytes()

"""Temporary: engine.recon.estimators against the old accumulator and live code, bit for bit."""

import numpy as np
import pytest

from engine.recon import estimators as est
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.coaxial_blur import blurred

from .idealised import accumulate, coded_patterns, make_bench

M, T, N = 16, 300, 24


# the old ConfocalAccumulator.normalized / differential, verbatim (self -> acc)
from engine.recon.estimate import make_estimate  # noqa: E402


def old_normalized(self, *, floodlit: str = "auto"):
    E1 = self.extracted_mean()
    F = self.floodlit(floodlit)
    f = self.realised_fill() if self._fill is None else self._fill
    s, s_valid = self.coaxial_share(floodlit=floodlit)
    kappa, _ = self.coaxial_parts()
    image = (E1 - (s * kappa + f * (1.0 - s)) * F.image) / (1.0 - s)
    return make_estimate(image, self.extracted_valid() & F.valid & s_valid,
                         self._sat_trials | F.saturated | self._sat_probe)


def old_differential(self, *, floodlit: str = "auto"):
    D = self.extracted_mean() - self.dark_mean()
    valid = self.extracted_valid() & self.dark_valid()
    saturated = self._sat_trials.copy()
    if self.coaxial.any():
        F = self.floodlit(floodlit)
        s, s_valid = self.coaxial_share(floodlit=floodlit)
        coax = self.coaxial[:, None, None]
        kappa, beta = self.coaxial_parts()
        D = np.where(coax, (D - s * (kappa - beta) * F.image) / (1.0 - s), D)
        valid &= ~coax | (F.valid & s_valid)
        saturated |= coax & (F.saturated | self._sat_probe)
    return make_estimate(D, valid, saturated)


@pytest.mark.parametrize("coaxial", [[False, True], [False, False]])
@pytest.mark.parametrize("fill", [None, 0.5])
@pytest.mark.parametrize("probe", ["none", "share", "blur"])
def test_accumulator(fill, probe, coaxial):
    if probe != "none" and not any(coaxial):
        pytest.skip("probes need a coaxial view")
    rng = np.random.default_rng(7)
    bench = make_bench(coded_patterns(rng, N=N, T=T, fill=0.5), M=M, shape_rc=(60, 80),
                       albedo_range=(0.5, 1.5))
    acc = ConfocalAccumulator(bench.trials.shape[1:], projector_count=M, coaxial=coaxial,
                              fill_fraction=fill, own_area_px=60 * 80 / T)
    if probe != "none":
        acc.add_coaxial_probe(bench.probe)
    if probe == "blur":
        acc.add_coaxial_pattern_probe(bench.probe * blurred(bench.lit[0], (1.5, 1.2)), bench.lit[0],
                                      views=[1])
    accumulate(bench, acc)
    for source in ("measured", "synthesized"):
        for new, old in ((acc.normalized(floodlit=source), old_normalized(acc, floodlit=source)),
                         (acc.differential(floodlit=source), old_differential(acc, floodlit=source))):
            np.testing.assert_array_equal(new.valid, old.valid)
            np.testing.assert_array_equal(new.saturated, old.saturated)
            np.testing.assert_array_equal(new.image.view(np.uint32), old.image.view(np.uint32))


# the old engine/live/images.py, verbatim
from engine.errors import SacError  # noqa: E402
from engine.live.images import ESTIMATORS, LiveImages, _mean_over_views  # noqa: E402
from engine.recon.estimate import Estimate  # noqa: E402

def old_images_from_rectified(r: dict, live, *, estimator: str = "differential",
                          camera: int | None = None, sap: bool = True) -> LiveImages:
    """:func:`live_images` from an already rectified window ``r`` (``live.rectified()``, its
    counts copied): the part that reads no live state, so it may run beside new trials."""
    if estimator not in ESTIMATORS:
        raise SacError(f"live estimator {estimator!r} must be one of {', '.join(ESTIMATORS)}")
    acc = live._acc
    n1, n0, N = r["n1"], r["n0"], r["N"]
    f = acc.fill_fraction if acc._fill is not None else r["lit_sum"] / N
    ok = r["valid"] & ~r["saturated"]
    E1 = r["E1"]
    F = r["Sa"] * np.float32(1.0 / (N * f))   # 0 in views whose Sa was not asked for
    s = np.where(acc.coaxial, np.float32(1.0 / acc.projector_count), np.float32(0))[:, None, None]
    if estimator == "differential":
        image = E1 - r["E0"]
        if acc.coaxial.any():
            image = (image - s * F) / (1 - s)
        valid = ok & (n1 > 0) & (n0 > 0)
    else:
        if acc._fill is None:   # the lit fraction realised at each pixel, as the accumulator's
            f = np.where(n1 > 0, r["fx_sum"] / np.maximum(n1, 1), f).astype(np.float32)
        image = (E1 - (s + np.float32(f) * (1 - s)) * F) / (1 - s)
        valid = ok & (n1 > 0)
    image = np.where(valid, image, np.float32(0)).astype(np.float32, copy=False)
    views = Estimate(image, valid, r["saturated"])
    camera = live.plan.calibration.central_camera() if camera is None else camera
    one = Estimate(image[camera], valid[camera], r["saturated"][camera])
    combined = _mean_over_views(image, valid)
    combined = Estimate(combined.image, combined.valid, r["saturated"].any(axis=0))
    return LiveImages(one, combined, _mean_over_views(F, ok) if sap else None, views, N)


@pytest.mark.parametrize("coaxial", [False, True])
@pytest.mark.parametrize("fill", [None, 0.5])
@pytest.mark.parametrize("estimator", ["differential", "normalized"])
@pytest.mark.parametrize("sap", [False, True])
def test_live(coaxial, fill, estimator, sap, monkeypatch):
    from engine.live import images
    from engine.live.camera_space import plan_camera_space
    from engine.live.window import LiveAccumulator
    from engine.patterns.sequence import generate
    from engine.recon.handmade import grid_calibration
    from tests.live.test_camera_space import smooth_frames

    cal = grid_calibration(grid_rc=(2, 2), camera_region_rc=(150, 180), ref_shape_rc=(120, 144),
                           seed=1, coaxial=coaxial)
    patterns = generate("pseudo-random", shape_rc=cal.ref_shape_rc, trials=12, tile_px=12, margin_px=2,
                        seed=3)
    live = LiveAccumulator(plan_camera_space(cal, patterns), window=12, fill_fraction=fill)
    for t, frame in enumerate(smooth_frames(cal, 12, noise=30)):
        live.add_trial(frame, t)
    r = live.rectified(sa_views=images.sa_views_needed(live, estimator=estimator, sap=sap))
    old = old_images_from_rectified(r, live, estimator=estimator, sap=sap)
    new = images.images_from_rectified(r, live, estimator=estimator, sap=sap)
    np.testing.assert_array_equal(new.views.valid, old.views.valid)
    np.testing.assert_array_equal(new.confocal_sap.valid, old.confocal_sap.valid)
    # the synthesised floodlit: a correctly rounded quotient now, a product with the rounded
    # reciprocal before: at most one float32 ulp apart
    sums = live.estimator_sums(r)
    F_new = est.synthesized_floodlit(sums)
    N, f = r["N"], est.mean_fill(sums)
    F_old = r["Sa"] * np.float32(1.0 / (N * f))
    assert np.all(np.abs(F_new - F_old) <= np.spacing(np.abs(F_old)))
    # given the old floodlit, every image is the old one bit for bit
    monkeypatch.setattr(est, "synthesized_floodlit", lambda sums: F_old)
    new = images.images_from_rectified(r, live, estimator=estimator, sap=sap)
    for a, b in ((new.views, old.views), (new.confocal, old.confocal), (new.confocal_sap, old.confocal_sap)):
        np.testing.assert_array_equal(a.image, b.image)
        np.testing.assert_array_equal(a.valid, b.valid)
    if sap:
        np.testing.assert_array_equal(new.sap.image, old.sap.image)

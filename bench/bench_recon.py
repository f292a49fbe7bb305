"""Speed of reconstruction, as ratios measured in one run on the same data.

1. Per-trial update for a paper-like rig (16 virtual cameras, 4x4 regions of 768x512 in one
   3072x2048 uint16 frame, 512x512 reference grid): rectify + update every estimator's sums,
   against the 16 bare warpPerspective calls of the same views (goal <= 1.5x) and against
   copying the frame.
2. SAP refocus of 16 rectified 512x512 views against 16 bare warpPerspective (goal <= 1.0x).
3. Median SAP against np.median(axis=0) (goal >= 5x faster).

Run: /tmp/venv/bin/python bench/bench_recon.py
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.handmade import grid_calibration
from engine.recon.rectify import camera_shifts_px, plan_rectification, rectify, refocus, saturation_mask
from engine.recon.sap import combine_views
from engine.recon.stream import TrialStream


def best_ms(fn, *, repeat: int = 7, number: int = 5) -> float:
    """Best of ``repeat`` mean times of ``number`` calls, in ms (robust to a busy machine)."""
    fn()
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - start) / number)
    return best * 1e3


def main() -> None:
    cv2.setNumThreads(cv2.getNumThreads())
    rng = np.random.default_rng(0)
    cal = grid_calibration(grid_rc=(4, 4), camera_region_rc=(512, 768), ref_shape_rc=(512, 512))
    plan = plan_rectification(cal)
    frame = rng.integers(0, 60000, cal.camera_format.array_shape, dtype=np.uint16)
    lit = rng.random(cal.ref_shape_rc) < 0.5
    extract = lit & (rng.random(cal.ref_shape_rc) < 0.8)
    acc = ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid)
    views = np.empty(plan.views_shape, np.float32)
    dsize = (cal.ref_shape_rc[1], cal.ref_shape_rc[0])
    crops = [frame[0, r0:r0 + h, c0:c0 + w] for r0, c0, h, w in plan.regions_rc]

    def bare_warps():
        for k, crop in enumerate(crops):
            cv2.warpPerspective(crop, plan.region_from_ref[k], dsize,
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)

    stream = TrialStream(plan, acc)
    serial = TrialStream(plan, ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid),
                         workers=1)

    def trial_update():
        stream.add_trial(frame, lit=lit, extract=extract)

    def trial_update_serial():
        serial.add_trial(frame, lit=lit, extract=extract)

    def trial_update_unfused():
        rectify(frame, plan, out=views)
        sat = saturation_mask(frame, plan)
        acc.add_trial(views, lit=lit, extract=extract, saturated=sat)

    t_bare = best_ms(bare_warps)
    t_copy = best_ms(frame.copy)
    t_rect = best_ms(lambda: rectify(frame, plan, out=views))
    t_trial = best_ms(trial_update)
    t_serial = best_ms(trial_update_serial)
    t_unfused = best_ms(trial_update_unfused)
    print(f"per-trial update (16 views, 3072x2048 uint16 -> 16x512x512): {t_trial:.2f} ms")
    print(f"  rectify alone {t_rect:.2f} ms, bare warps {t_bare:.2f} ms, frame copy {t_copy:.2f} ms")
    print(f"  update / bare warps = {t_trial / t_bare:.2f}x (goal <= 1.5x)")
    print(f"  update / frame copy = {t_trial / t_copy:.2f}x")
    print(f"  one thread: {t_serial:.2f} ms = {t_serial / t_bare:.2f}x bare warps; rectify then "
          f"add_trial (unfused): {t_unfused:.2f} ms = {t_unfused / t_bare:.2f}x")
    stream.close()
    views = stream.views.copy()

    shifts = camera_shifts_px(cal, 40.0)
    out = np.empty_like(views)
    valid = plan.valid

    def bare_ref_warps():
        for k in range(views.shape[0]):
            cv2.warpPerspective(views[k], plan.region_from_ref[0], dsize,
                                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)

    t_ref = best_ms(lambda: refocus(views, shifts, valid=valid, out=out))
    t_ref_bare = best_ms(bare_ref_warps)
    print(f"SAP refocus of 16 views at 512x512: {t_ref:.2f} ms vs 16 bare warpPerspective "
          f"{t_ref_bare:.2f} ms = {t_ref / t_ref_bare:.2f}x (goal <= 1.0x)")
    t_mean = best_ms(lambda: combine_views(out, method="mean"))
    print(f"  mean SAP combine {t_mean:.2f} ms")

    t_med = best_ms(lambda: combine_views(views, method="median"))
    t_np = best_ms(lambda: np.median(views, axis=0), repeat=3, number=2)
    print(f"median SAP {t_med:.2f} ms vs np.median {t_np:.2f} ms = {t_np / t_med:.1f}x faster "
          "(goal >= 5x)")
    partial = valid.copy()
    partial[3, :, :64] = False
    t_med_partial = best_ms(lambda: combine_views(views, valid=partial, method="median"))
    t_nan = best_ms(lambda: np.nanmedian(np.where(partial, views, np.nan), axis=0), repeat=3,
                    number=1)
    print(f"median SAP with one view 1/8 invalid {t_med_partial:.2f} ms vs np.nanmedian "
          f"{t_nan:.2f} ms = {t_nan / t_med_partial:.1f}x faster")


if __name__ == "__main__":
    main()

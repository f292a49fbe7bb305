"""Speed of reconstruction, as ratios measured in one run on the same data.

1. Per-trial update for a paper-like rig (16 virtual cameras, 4x4 regions of 768x512 in one
   3072x2048 uint16 frame, 512x512 reference grid): rectify + update every estimator's sums
   (``TrialStream.add_trial``), against the 16 bare warpPerspective calls of the same views
   (goal <= 1.5x) and against copying the frame.
2. Mean combine of 16 512x512 views against 16 bare warpPerspective (refocusing is
   rectification through the plane's homographies: item 1's rectify figure).
3. Median SAP against np.median(axis=0) (goal >= 5x faster).

Timing: the candidates of each comparison run interleaved, one call each per round, and each
keeps its best round, so that load from other processes hits them alike.

Run: /tmp/venv/bin/python bench/bench_recon.py [rounds]
"""

from __future__ import annotations

import sys

import cv2
import numpy as np

from timing import interleaved_ms  # noqa: E402  (bench/timing.py)

from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.handmade import grid_calibration
from engine.recon.rectify import plan_rectification, rectify, saturation_mask
from engine.recon.sap import combine_views
from engine.recon.stream import TrialStream

WARP = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP


def trial_update(cal, rounds: int, label: str) -> np.ndarray:
    """Print the per-trial update figures for ``cal``; return the last rectified views."""
    rng = np.random.default_rng(0)
    plan = plan_rectification(cal)
    level = int(plan.saturation_level)
    frame = rng.integers(0, level, cal.camera_format.array_shape, dtype=np.uint16)
    lit = rng.random(cal.ref_shape_rc) < 0.5
    extract = lit & (rng.random(cal.ref_shape_rc) < 0.8)   # with margins: three sums per view
    dsize = (cal.ref_shape_rc[1], cal.ref_shape_rc[0])
    crops = [frame[0, r0:r0 + h, c0:c0 + w] for r0, c0, h, w in plan.regions_rc]

    def new_acc():
        return ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid)

    stream = TrialStream(plan, new_acc())
    serial = TrialStream(plan, new_acc(), workers=1)
    lean = TrialStream(plan, new_acc(), keep_views=False)
    unfused_acc = new_acc()
    views = np.empty(plan.views_shape, np.float32)

    def bare_warps():  # the same warps rectification does, nothing else
        for k, crop in enumerate(crops):
            cv2.warpPerspective(crop, plan.region_from_ref[k], dsize, flags=WARP,
                                borderMode=cv2.BORDER_REPLICATE)

    def unfused():
        rectify(frame, plan, out=views)
        unfused_acc.add_trial(views, lit=lit, extract=extract, saturated=saturation_mask(frame, plan))

    t = interleaved_ms({
        "bare": bare_warps, "copy": frame.copy,
        "rectify": lambda: rectify(frame, plan, out=views),
        "stream": lambda: stream.add_trial(frame, lit=lit, extract=extract),
        "serial": lambda: serial.add_trial(frame, lit=lit, extract=extract),
        "lean": lambda: lean.add_trial(frame, lit=lit, extract=extract),
        "unfused": unfused}, rounds)
    V, rows, cols = plan.views_shape
    shape = "x".join(str(v) for v in cal.camera_format.shape_rc[::-1])
    print(f"{label}: per-trial update ({V} views, {shape} uint16 -> {V}x{rows}x{cols}, margins): "
          f"{t['stream']:.2f} ms")
    print(f"  bare warps {t['bare']:.2f} ms, rectify alone {t['rectify']:.2f} ms, frame copy "
          f"{t['copy']:.2f} ms")
    print(f"  update / bare warps = {t['stream'] / t['bare']:.2f}x (goal <= 1.5x)")
    print(f"  update / frame copy = {t['stream'] / t['copy']:.1f}x")
    print(f"  one thread {t['serial']:.2f} ms = {t['serial'] / t['bare']:.2f}x; rectify then "
          f"add_trial {t['unfused']:.2f} ms = {t['unfused'] / t['bare']:.2f}x; without keeping "
          f"the views {t['lean']:.2f} ms = {t['lean'] / t['bare']:.2f}x")
    views = stream.views.copy()
    for s in (stream, serial, lean):
        s.close()
    return views


def main(rounds: int = 40) -> None:
    cal = grid_calibration(grid_rc=(4, 4), camera_region_rc=(512, 768), ref_shape_rc=(512, 512))
    views = trial_update(cal, rounds, "hand-made 4x4 rig")
    try:  # the shipped paper rig, geometry from the simulator's truth (ref grid 400x320)
        from engine.rigs.build import build_rig
        from engine.rigs.schema import load_rig
        from engine.sim.truth import calibration_from_truth
        paper = calibration_from_truth(build_rig(load_rig("paper")))
    except ImportError:
        paper = None
    if paper is not None:
        trial_update(paper, rounds, "paper rig")
    plan = plan_rectification(cal)
    dsize = (cal.ref_shape_rc[1], cal.ref_shape_rc[0])


    def bare_ref_warps():
        for k in range(views.shape[0]):
            cv2.warpPerspective(views[k], plan.region_from_ref[0], dsize, flags=WARP)

    partial = plan.valid.copy()
    partial[3, :, :64] = False
    t = interleaved_ms({
        "bare": bare_ref_warps,
        "mean": lambda: combine_views(views, method="mean"),
        "median": lambda: combine_views(views, method="median"),
        "np_median": lambda: np.median(views, axis=0),
        "median_partial": lambda: combine_views(views, valid=partial, method="median"),
        "nanmedian": lambda: np.nanmedian(np.where(partial, views, np.nan), axis=0)},
        max(3, rounds // 4))
    print(f"mean combine of 16 views at 512x512: {t['mean']:.2f} ms vs 16 bare warpPerspective "
          f"{t['bare']:.2f} ms = {t['mean'] / t['bare']:.2f}x")
    print(f"median SAP {t['median']:.2f} ms vs np.median {t['np_median']:.2f} ms = "
          f"{t['np_median'] / t['median']:.1f}x faster (goal >= 5x)")
    print(f"median SAP, one view 1/8 invalid {t['median_partial']:.2f} ms vs np.nanmedian "
          f"{t['nanmedian']:.2f} ms = {t['nanmedian'] / t['median_partial']:.1f}x faster")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 40)

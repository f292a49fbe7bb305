"""How much an 8 degree tilt changes what each consumer of the focal plane makes, and that it
changes it exactly as it changes the acquisition's own frames (``build_run``).

For the demo rig's true calibration and a 2-trial permuted design (16 px tiles), on the plane
6 mm in front of the reference plane tilted by ``--tilt`` degrees down the rows: the fraction
of pixels of the pattern preview, the matte's projector frame and live mode's projector frames
that differ from the untilted plane's, and whether each equals the acquisition's (1 = bit for
bit). tests/lab/test_focal_plane_consumers.py and tests/live/test_camera_space.py assert the
same equalities (and the relit capture and the reprocessed session, which need renders).

    PYTHONPATH=. python bench/bench_tilt_consumers.py [--tilt 8]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from engine.base.plan import Plan
from engine.geometry.plane_induced import FocalPlane
from engine.lab.model import LabModel, open_bench
from engine.lab.patterns import PatternSettings
from engine.live.session import LiveSession
from engine.pipeline.products import linear_light_codes, matte_frame
from engine.pipeline.run import build_run
from engine.projection.compose import compose_projector_frame


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tilt", type=float, default=8.0, help="tilt down the rows, degrees")
    ap.add_argument("--depth", type=float, default=6.0, help="focal plane depth, mm")
    args = ap.parse_args()
    tilted, flat = FocalPlane(args.depth, args.tilt), FocalPlane(args.depth)
    model = LabModel()
    model.set_bench(open_bench("demo", "soldier"), "demo", "soldier")
    model.set_settings(PatternSettings(family="permuted", trials=2, tile_px=16, margin_px=2))
    cal, patterns = model.calibration, model.patterns()
    plan = Plan.for_patterns(patterns)
    step = dataclasses.replace(plan.step(plan.head_count + 1), frame_id=0)  # trial 1, id 0

    def run(plane):
        return build_run(dataclasses.replace(plan, focal_plane=plane), cal, patterns=patterns,
                         listen=False).frames

    def changed(a, b) -> float:
        return float(np.mean(np.asarray(a) != np.asarray(b)))

    preview, preview_flat = (model.pattern_preview(1, focal_plane=p)[1] for p in (tilted, flat))
    print(f"pattern preview: {100 * changed(preview, preview_flat):.2f} % of pixels changed; "
          f"equals the acquisition's frame: {int(np.array_equal(preview, run(tilted)(step)[0]))}")
    rng = np.random.default_rng(0)
    alpha = rng.random(cal.ref_shape_rc).astype(np.float32)
    matte, matte_flat = (matte_frame(alpha, cal, focal_plane=p) for p in (tilted, flat))
    same = np.array_equal(matte, compose_projector_frame(linear_light_codes(alpha, cal),
                                                         run(tilted).calibration, sampling="linear"))
    print(f"matte relight frame: {100 * changed(matte, matte_flat):.2f} % changed; composed "
          f"with the acquisition's homographies: {int(same)}")
    live = LiveSession(cal, patterns, lambda *a, **k: None, window=len(patterns), focal_plane=tilted)
    live_flat = LiveSession(cal, patterns, lambda *a, **k: None, window=len(patterns), focal_plane=flat)
    # live trial t stamps frame id t: the plan without a head stamps step t alike
    trials = build_run(Plan.for_patterns(patterns, focal_plane=tilted, floodlit=False), cal,
                       patterns=patterns, listen=False)
    equal = all(np.array_equal(live.projector_frame(p), trials.frames(trials.plan.step(p)))
                for p in range(len(patterns)))
    moved = changed(live.projector_frame(1), live_flat.projector_frame(1))
    print(f"live projector frames: {100 * moved:.2f} % changed; equal to the acquisition's: "
          f"{int(equal)}")


if __name__ == "__main__":
    main()

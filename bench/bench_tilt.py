"""A tilted screen in the simulator, focused with the right and the wrong tilt.

The screen (textured, on the demo rig) is turned about the reference grid's horizontal axis by
``--tilt`` degrees, so its depth runs over about +-tan(tilt) * 38 mm across the field. For
each focus (untilted screen focused untilted; tilted screen with the right tilt; with no
tilt; with the opposite tilt) the confocal response C / F of the central camera is measured
over the screen: its median and 5th percentile, relative to the untilted case's median.

    PYTHONPATH=. python bench/bench_tilt.py [--tilt 25] [--trials 16]
"""

from __future__ import annotations

import argparse

import numpy as np

from engine.demo.acquire import confocal_run
from engine.devices.simulated import SimulatedBench
from engine.geometry.plane_induced import FocalPlane
from engine.pipeline.products import make_products
from engine.sim.renderer import SimOptions
from engine.sim.load import make_renderer
from engine.sim.truth import ground_truth
from engine.sweep.stack import cross_sections


def tilted_screen(pitch_deg: float) -> dict:
    # scene tilt_deg = (yaw, pitch): pitch turns it about the column axis, so its depth grows
    # down the rows by tan(pitch), the engine's tilt_rows_deg
    return {"schema": "sac-scene", "schema_version": 1, "name": f"tilted{pitch_deg:g}",
            "objects": [{"type": "plane", "name": "screen", "center_mm": [0, 0, 0],
                         "size_mm": [140, 140], "tilt_deg": [0.0, pitch_deg],
                         "texture": {"kind": "constant", "albedo": 0.85}}]}


def response(pitch_deg: float, focus_tilt_rows_deg: float, *, trials: int, seed: int = 0):
    """(C / F over the screen, the screen mask) for a screen pitched ``pitch_deg``, focused at
    depth 0 with ``focus_tilt_rows_deg``."""
    renderer = make_renderer("demo", tilted_screen(pitch_deg), seed=seed, options=SimOptions())
    rig = SimulatedBench(renderer=renderer)
    calibration = rig.calibration_truth()
    listener = confocal_run(rig, calibration, family="pseudo-random", trials=trials, tile_px=8,
                            margin_px=2, seed=seed, focal_plane=FocalPlane(0.0, focus_tilt_rows_deg))
    products = make_products(listener, estimators=("normalized",))
    listener.close()
    single, _ = cross_sections(products)
    truth = ground_truth(renderer)
    screen = truth.visible_object == 0
    return single, screen & np.isfinite(single)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tilt", type=float, default=25.0)
    ap.add_argument("--trials", type=int, default=16)
    args = ap.parse_args()
    t = args.tilt
    base, base_mask = response(0.0, 0.0, trials=args.trials)
    ref = float(np.median(base[base_mask]))
    own = base[base_mask] / ref
    print(f"untilted screen focused untilted: C/F median {ref:.4f} (the on-plane response); "
          f"5th percentile {np.percentile(own, 5):.3f}, {100 * np.mean(own >= 0.9):.0f}% of the screen >= 0.9")
    for label, focus in (("right tilt", t), ("no tilt", 0.0), ("opposite tilt", -t)):
        q, mask = response(t, focus, trials=args.trials)
        rel = q[mask] / ref
        print(f"screen tilted {t:g} deg, focus {label:>13} ({focus:+g} deg): median {np.median(rel):.3f}, "
              f"5th percentile {np.percentile(rel, 5):.3f} of the untilted on-plane response, "
              f"{100 * np.mean(rel >= 0.9):.0f}% of the screen >= 0.9")


if __name__ == "__main__":
    main()

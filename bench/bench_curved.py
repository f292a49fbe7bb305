"""The curved (orthotomic-like) rig: confocal cross-section of `relief` refocused off the reference
plane with the exact plane-induced homographies vs the translation-only model.

The relief scene is moved ``--depth`` mm towards the devices (its shapes then span the same
depths about the focal plane as the demo's relief does about the reference plane).

The translation-only calibration is the same truth with every device's height dropped (plane +
parallax as if all centres lay on one aperture plane). For each, the demo's relief recipe is
acquired focused at ``--depth`` and the band (confocal / floodlit of the central camera against
the true depth) measured and compared with its prediction (``engine.recon.depth_of_field``,
exact maps); also the peak of the band and the on-band sharpness (gradient energy).

    PYTHONPATH=. python bench/bench_curved.py [--depth 40]
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from engine.demo.acquire import confocal_run
from engine.demo.figures import band_figures
from engine.demo.run import RECIPES
from engine.devices.simulated import SimulatedBench
from engine.geometry.plane_induced import FocalPlane
from engine.pipeline.products import make_products
from engine.sim.truth import ground_truth


def flattened(calibration):
    return replace(calibration, projectors=tuple(replace(d, height_mm=None) for d in calibration.projectors),
                   cameras=tuple(replace(d, height_mm=None) for d in calibration.cameras))


def band(rig, calibration, truth, depth_mm: float, *, prediction_calibration, trials=None) -> dict:
    recipe = dict(RECIPES["relief"])
    if trials:
        recipe["trials"] = trials
    listener = confocal_run(rig, calibration, focal_plane=FocalPlane(depth_mm), **recipe)
    products = make_products(listener, estimators=("normalized",))
    listener.close()
    figures = band_figures(products, truth, prediction_calibration,
                           tile_px=recipe["tile_px"], margin_px=recipe["margin_px"])
    figures["peak"] = float(np.nanmax(figures["profile_response"]))
    return figures


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depth", type=float, default=40.0)
    ap.add_argument("--trials", type=int, default=None)
    args = ap.parse_args()
    from engine.sim.load import make_renderer
    from engine.sim.scene import load_scene_document

    scene = load_scene_document("relief")
    for obj in scene["objects"]:
        obj["center_mm"] = [*obj["center_mm"][:2], obj["center_mm"][2] + args.depth]
    rig = SimulatedBench(renderer=make_renderer("curved", scene, seed=0))
    exact = rig.calibration_truth()
    # what the central camera's view rectified at the focal plane shows at each pixel
    truth = ground_truth(rig.renderer, camera=exact.central_camera(), focal_depth_mm=args.depth)
    heights = [exact.center_px(d)[2] * exact.ref_px_mm for d in exact.projectors]
    print(f"curved rig: device heights {min(heights):.0f}..{max(heights):.0f} mm; relief focused at "
          f"{args.depth:+g} mm")
    for label, cal in (("exact", exact), ("translation-only", flattened(exact))):
        f = band(rig, cal, truth, args.depth, prediction_calibration=exact, trials=args.trials)
        print(f"{label:>17}: band FWHM {f['measured_fwhm_mm']:.2f} mm measured, "
              f"{f['predicted_fwhm_mm']:.2f} mm predicted (ratio {f['fwhm_ratio']:.3f}); "
              f"band peak C/F {f['peak']:.3f}")


if __name__ == "__main__":
    main()

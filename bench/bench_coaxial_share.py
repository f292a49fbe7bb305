"""Off-plane residual of the normalised estimator on ``blocks``, per coaxial camera, with the
coaxial share s = 1/M, measured for the central camera only, measured for every camera (one
probe step per virtual projector), and with the blur of each camera's coaxial light measured
too (``coaxial_probe="all"``: each projector's probe is followed by the projector lit with
trial 0's pattern, ``engine.recon.coaxial_blur``), realised fill throughout.

    PYTHONPATH=. python bench/bench_coaxial_share.py [--grid-offsets fixed] [--no-blur | --idealised]
        [--kappa-sigma 1.3 2.0] [--trials N] [--seeds 0 1 2]

Residual = mean C over off-plane pixels / mean C over on-plane pixels of that camera (as in
``sac demo --scene blocks``'s contrast figure). ``--no-blur`` turns the simulator's projector
and camera blur off, ``--idealised`` also noise, crosstalk and vignetting: what is left is the
part of the residual that blur does not explain. ``--kappa-sigma`` prints the residual when the
coaxial term is modelled as the pattern blurred by a Gaussian of that sigma (reference px), the
part of the coaxial light an extracted pixel really receives (the design note assumes all).
``--trials`` and ``--seeds`` tell a bias from the off-plane mottle, whose share of one run's
residual falls as 1/sqrt(trials): with several seeds, the mean per camera is printed last.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from engine.demo.acquire import confocal_run  # noqa: E402
from engine.demo.figures import off_plane_residuals  # noqa: E402
from engine.demo.run import RECIPES  # noqa: E402
from engine.devices.simulated import SimulatedBench  # noqa: E402
from engine.sim.renderer import SimOptions  # noqa: E402
from timing import cpu_model  # noqa: E402  (bench/timing.py)


def row(label: str, values) -> None:
    v = 100 * np.asarray(values)
    print(f"{label:34s} " + " ".join(f"{x:+5.2f}" for x in v)
          + f"   range {v.min():+.2f}..{v.max():+.2f}%")


def residuals(rig, calib, recipe, C, acc) -> list[float]:
    return list(off_plane_residuals(rig.renderer, calib, C, acc.floodlit(), tile_px=recipe["tile_px"],
                                    margin_px=recipe["margin_px"]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid-offsets", default="random", choices=("random", "fixed"))
    ap.add_argument("--no-blur", action="store_true")
    ap.add_argument("--idealised", action="store_true")
    ap.add_argument("--kappa-sigma", type=float, nargs="*", default=())
    ap.add_argument("--trials", type=int, default=RECIPES["blocks"]["trials"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = ap.parse_args()
    options = SimOptions.idealised() if args.idealised else SimOptions()
    if args.no_blur:
        options = dataclasses.replace(options, projector_blur=False, camera_blur=False)
    started = time.perf_counter()
    per_seed = [one_seed(args, options, seed) for seed in args.seeds]
    if len(per_seed) > 1:
        print(f"means over seeds {' '.join(map(str, args.seeds))}, then the standard error of a "
              f"camera's mean and of the mean over cameras:")
        for label in per_seed[0]:
            values = 100 * np.array([r[label] for r in per_seed])  # (seeds, cameras)
            row(label, values.mean(axis=0) / 100)
            camera_se = values.std(axis=0, ddof=1).mean() / np.sqrt(len(values))
            overall = values.mean(axis=1)
            print(f"{'':34s} se {camera_se:.2f}% a camera; all cameras {overall.mean():+.2f} "
                  f"+- {overall.std(ddof=1) / np.sqrt(len(overall)):.2f}%")
    print(f"{time.perf_counter() - started:.0f} s on {cpu_model()}")


def one_seed(args, options, seed: int) -> dict[str, list[float]]:
    """Print one run's residuals per camera (scene, patterns and noise from ``seed``)."""
    rig = SimulatedBench("demo", "blocks", seed=seed, options=options)
    calib = rig.calibration_truth()
    recipe = {**RECIPES["blocks"], "grid_offsets": args.grid_offsets, "trials": args.trials}
    listener = confocal_run(rig, calib, seed=seed, coaxial_probe="all", **recipe)
    acc = listener.accumulator
    central = calib.central_camera()
    print(f"blocks, seed {seed}, {recipe['family']} {recipe['trials']} trials, grid {args.grid_offsets}, "
          f"{'idealised' if args.idealised else 'no blur' if args.no_blur else 'full'} simulator; "
          f"residual % of the on-plane signal, cameras 0..{len(calib.cameras) - 1} "
          f"(central {central})")
    blur = acc.coaxial_blur_px
    sharp = copy.deepcopy(acc)
    sharp.probes.forget_blur()      # the shares alone: coaxial light taken sharp
    nominal = copy.deepcopy(sharp)
    nominal.probes.forget_flood(slice(None))
    one = copy.deepcopy(sharp)
    one.probes.forget_flood(np.arange(len(calib.cameras)) != central)
    found = {"s = 1/M": nominal.normalized(), "s measured, central camera only": one.normalized(),
             "s measured per camera": sharp.normalized(),
             "s and coaxial blur per camera": acc.normalized(),
             "  (differential estimator)": acc.differential()}
    found = {label: residuals(rig, calib, recipe, C, acc) for label, C in found.items()}
    for label, values in found.items():
        row(label, values)
    s, _ = acc.coaxial_share()
    print(f"{'measured share, median':34s} " + " ".join(f"{np.median(x):.4f}"[1:] for x in s)
          + f"   (1/M = {1 / len(calib.projectors):.4f})")
    print(f"{'coaxial blur sigma cols,rows px':34s} " + " ".join(f"{b[0]:.1f},{b[1]:.1f}" for b in blur))
    if args.kappa_sigma:
        E1, F, fx = sharp.extracted_mean(), sharp.floodlit(), sharp.realised_fill()
        masks = [listener.patterns.trial(t) for t in range(acc.trial_count)]
        base = sharp.normalized()
        for sigma in args.kappa_sigma:
            kappa = sum(cv2.GaussianBlur(lit.astype(np.float32), (0, 0), sigma) * ext
                        for lit, ext in masks) / np.maximum(acc.n1, 1)
            image = (E1 - (s * kappa + fx * (1 - s)) * F.image) / (1 - s)
            C = dataclasses.replace(base, image=image)
            row(f"per camera, coaxial blur {sigma:g} px", residuals(rig, calib, recipe, C, acc))
    return found


if __name__ == "__main__":
    main()

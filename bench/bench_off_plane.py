"""Off-plane residual of both estimators on ``blocks``, every pattern family, over seeds.

For each seed (scene noise and patterns) and family, one acquisition of ``sac demo --scene
blocks``'s simulated bench (full simulator; measured coaxial shares and coaxial blur per camera,
``coaxial_probe="all"``) and, per coaxial camera, the mean confocal value over its off-plane
pixels over its mean on the focal plane (``engine.demo.figures.off_plane_residuals``); the
figure per seed is the mean over the 16 cameras, then the mean over seeds with its standard
error. Off-plane pixels lie beyond each design's hot spot: its tile, or for a correlated family
(sinuous, random tiles) its correlation radius (``PatternSequence.correlation_radius_px``).

Designs: the blocks recipe (8 px tiles, 1 px margins, 32 trials) for the random families;
multispot at its own spacing (the demo's scan, 16 px tiles, 2 px margins, s from the scene's
depths for every camera, one pass); scan and Hadamard on 24 px tiles (121 tiles: 121 and 127 trials; 8 px tiles
would need 1024 and 2047). The floodlit and the 32 probe steps are captured once per seed.
``--trials`` sets the random families' trial count (default the recipe's 32).

The normalised residual is split into its sources (``docs/estimators.md``, "Seed-to-seed
spread"): with ``w0 = n0 / (n1 + n0)``, ``C = U + w0 D'`` exactly, ``U`` the all-trials mean
``(n1 E1 + n0 E0)/(n1 + n0)`` less what the fill model expects of it (the realised duty of
the tiles the off-plane rays land on, against the design's fill: a term common to every
off-plane pixel of a seed) and ``D'`` a differential (``E1 - E0 - (f - g) F``, coaxial form);
the bench prints ``U``'s residual as ``duty``.

    PYTHONPATH=. python bench/bench_off_plane.py [--seeds 0 1 ...] [--families ...] [--q-max 0]
        [--trials 32] [--json runs.jsonl]
    PYTHONPATH=. python bench/bench_off_plane.py --from-json a.jsonl b.jsonl   (their summary)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from engine.base.plan import Plan  # noqa: E402
from engine.demo.figures import off_plane_residuals  # noqa: E402
from engine.demo.run import RECIPES, SCAN  # noqa: E402
from engine.recon.depth_of_field import multispot_spacing_tiles  # noqa: E402
from engine.devices.simulated import SimulatedBench  # noqa: E402
from engine.patterns.sequence import generate  # noqa: E402
from engine.pipeline.frames import PlanFrames, coaxial_probe_pattern, probe_projectors, probed_cameras  # noqa: E402
from engine.pipeline.listener import ConfocalListener  # noqa: E402
from engine.pipeline.run import run_in_memory  # noqa: E402
from engine.recon import estimators  # noqa: E402
from engine.sim.truth import ground_truth  # noqa: E402
from timing import cpu_model  # noqa: E402

FAMILIES = ("pseudo-random", "permuted", "random-tiles", "sinuous", "hadamard", "multispot", "scan")
BLOCKS = {k: RECIPES["blocks"][k] for k in ("trials", "tile_px", "margin_px")}
BIG_TILE_PX = 24   # scan and Hadamard: 121 tiles, 121 and 127 trials (8 px: 1024 and 2047)


def duty_term(acc) -> np.ndarray:
    """(V, rows, cols) ``U``: the normalised estimate's term common to a seed's off-plane pixels,
    the mean over the extracted and dark trials less what the fill model expects of it
    (``C - U = w0 (E1 - E0 - s (kappa - beta) F - (1 - s)(f - g) F) / (1 - s)``)."""
    sums = acc.sums(all_trials=False)
    F = acc.floodlit().image
    s, _ = acc.coaxial_share()
    kappa, beta = acc.coaxial_parts()
    f, g = estimators.realised_fill(sums), estimators.dark_fill(sums)
    counted = np.maximum(sums.n1 + sums.n0, 1)
    w1, w0 = sums.n1 / counted, sums.n0 / counted
    expected = s * (w1 * kappa + w0 * beta) + (1 - s) * (w1 * f + w0 * g)
    return (w1 * sums.E1 + w0 * sums.E0 - expected * F) / (1 - s)


def design(family: str, rig, calib, trials: int = BLOCKS["trials"]) -> dict:
    if family == "multispot":
        # its own spacing for every camera (the demo's scan spaces for the reference camera
        # alone: the others' rays reach the next spot, +0.2..+1.4 % on seed 0); one pass: the
        # residual is the estimators', per trial
        depths = ground_truth(rig.renderer).depth_mm
        depths = np.concatenate([[-1.0, 1.0], depths[np.isfinite(depths)]])
        spacing = multispot_spacing_tiles(calib, tile_px=SCAN["tile_px"],
                                          depth_range_mm=(float(depths.min()), float(depths.max())))
        return {**SCAN, "spacing_tiles": spacing, "passes": 1}
    if family in ("scan", "hadamard"):
        return dict(family=family, trials=None, tile_px=BIG_TILE_PX, margin_px=1)
    return dict(family=family, **{**BLOCKS, "trials": trials})


def one_seed(seed: int, families, q_max: float = 0.02, trials: int = BLOCKS["trials"]) -> dict:
    """Every family's residuals on one seed's scene. The floodlit and the coaxial probes (share
    and blur per camera) are captured once and given to every family's listener before its
    trials: they do not depend on the patterns (the blur probe's pattern goes with its frames)."""
    rig = SimulatedBench("demo", "blocks", seed=seed)
    calib = rig.calibration_truth()
    rig.camera.open()
    first = generate(**{**dict(family="pseudo-random", **BLOCKS), "shape_rc": calib.ref_shape_rc, "seed": seed})
    probe_plan = Plan.for_patterns(first, floodlit=True, coaxial=probe_projectors(calib), coaxial_blur=True)
    frames = PlanFrames(calib, first, focal_plane=probe_plan.focal_plane)
    probes = []
    for step in probe_plan.steps():
        if step.kind != "trial":
            rig.projector.show(frames(step), frame_id=step.frame_id)
            probes.append((step, rig.camera.capture().image))
    probe_pattern = coaxial_probe_pattern(first)
    out = {}
    for family in families:
        recipe = design(family, rig, calib, trials)
        patterns = generate(shape_rc=calib.ref_shape_rc, seed=seed, **recipe)
        listener = ConfocalListener(calib, patterns)
        for step, image in probes:
            if step.kind == "coaxial_pattern":
                listener.stream.add_coaxial_pattern_probe(
                    image, probe_pattern, views=probed_cameras(listener.calibration, step.projector))
            else:
                listener.on_frame(step, image)
        plan = Plan.for_patterns(patterns, floodlit=False)
        run_in_memory(rig.projector, rig.camera, plan, PlanFrames(calib, patterns), listener)
        acc = listener.accumulator
        radius = patterns.correlation_radius_px
        reach = dict(tile_px=recipe["tile_px"], margin_px=recipe["margin_px"]) if radius is None \
            else dict(tile_px=radius, margin_px=0)
        F = acc.floodlit()
        r = {"trials": len(patterns), "own_area_px": patterns.fill_model.own_area_px}
        for name in ("normalized", "differential"):
            r[name] = off_plane_residuals(rig.renderer, calib, getattr(acc, name)(), F, q_max=q_max,
                                          **reach).tolist()
        r["duty"] = off_plane_residuals(rig.renderer, calib, acc.normalized(), F, q_max=q_max,
                                        part=duty_term(acc), **reach).tolist()
        listener.close()
        out[family] = r
        print(f"seed {seed} {family:13s} ({r['trials']} trials): off/on normalised "
              f"{100 * np.mean(r['normalized']):+.3f}%, differential "
              f"{100 * np.mean(r['differential']):+.3f}%, normalised's duty term "
              f"{100 * np.mean(r['duty']):+.3f}% (mean of the cameras)", flush=True)
    return out


def summary(found: dict, seeds) -> None:
    """Each family's mean over seeds of the mean over cameras, with its standard error."""
    print(f"\nmean over seeds {' '.join(map(str, seeds))} of the mean over cameras, +- its "
          "standard error, % of the on-plane signal:")
    for family, runs in found.items():
        text = []
        for name in ("normalized", "differential", "duty"):
            if not all(name in r for r in runs):
                continue
            per_seed = 100 * np.array([np.mean(r[name]) for r in runs])
            sd = per_seed.std(ddof=1) if len(per_seed) > 1 else np.nan
            text.append(f"{name} {per_seed.mean():+.3f} +- {sd / np.sqrt(len(per_seed)):.3f} "
                        f"(sd {sd:.3f})")
        if all("duty" in r for r in runs):   # what is left of the normalised without the duty
            rest = 100 * np.array([np.mean(r["normalized"]) - np.mean(r["duty"]) for r in runs])
            sd = rest.std(ddof=1) if len(rest) > 1 else np.nan
            text.append(f"normalized - duty {rest.mean():+.3f} +- {sd / np.sqrt(len(rest)):.3f} (sd {sd:.3f})")
        trials = sorted({r["trials"] for r in runs})
        print(f"{family:13s} {'   '.join(text)}   ({len(runs)} seeds, {trials} trials)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    ap.add_argument("--families", nargs="+", default=list(FAMILIES))
    ap.add_argument("--trials", type=int, default=BLOCKS["trials"],
                    help="trials of the random families (pseudo-random, permuted, random tiles, "
                         "sinuous; default the blocks recipe's)")
    ap.add_argument("--json", type=Path, default=None, help="append each run's figures here")
    ap.add_argument("--q-max", type=float, default=0.02,
                    help="off-plane pixels lie where at most this share of the rays still hits the "
                         "tile (0: none; default the demo's 2 %%)")
    ap.add_argument("--from-json", type=Path, nargs="+", default=None,
                    help="print the summary of runs appended by --json (several processes)")
    args = ap.parse_args()
    if args.from_json:
        found, seeds = {}, set()
        for path in args.from_json:
            for line in path.read_text().splitlines():
                r = json.loads(line)
                found.setdefault(r["family"], []).append(r)
                seeds.add(r["seed"])
        summary(found, sorted(seeds))
        return
    started = time.perf_counter()
    found: dict = {}
    for seed in args.seeds:
        for family, r in one_seed(seed, args.families, args.q_max, args.trials).items():
            found.setdefault(family, []).append(r)
            if args.json:
                with open(args.json, "a") as fh:
                    fh.write(json.dumps({"seed": seed, "family": family, **r}) + "\n")
    summary(found, args.seeds)
    print(f"{time.perf_counter() - started:.0f} s on {cpu_model()}")


if __name__ == "__main__":
    main()

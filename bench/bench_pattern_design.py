"""Quality per trial of every pattern family, and the designed family's prediction (issue 25).

For each case (rig, scene, tiles), family, trial count T and seed, a floodlit step plus T
trials on the simulated bench, the reference camera's normalised confocal image and:

- NCC with the simulator's unoccluded on-plane truth (the target's albedo, ``ground_truth``)
  over the valid pixels (the demo's ``soldier_correlation`` figure);
- the off-plane residual's spread: sd of C / F over the off-plane pixels beyond the hot spot
  over its mean on the plane (``contrast_masks``; albedo-free);

then, per family, the fewest T whose mean NCC reaches pseudo-random's at 32 trials (and whose
mean spread is as low). Means over the seeds, with standard errors (sd / sqrt(seeds)). The
designed family is designed for the reference camera (``--design-cameras all``: every camera)
over the depths the scene's visible surfaces span.

``--check``: the designed pattern (demo rig, 16 px tiles, margin 2, T trials, range -40:40 mm)
on a uniform plane at depths inside and outside the range: the predicted relative residual
``predicted_residual`` against the measured C / ((1 - f) F), mean and sd over the pixels, per
seed; ``--sheet PNG``: a contact sheet of 12-trial confocal images, designed vs pseudo-random.

    PYTHONPATH=. python bench/bench_pattern_design.py [--cases blocks,soldier,curved]
        [--trials 8,12,16,24,32] [--seeds 0,1,2] [--check] [--sheet out/sheet.png]

``blocks``: the shipped scene's screen is uniform (an NCC with a constant is undefined), so
the bench prints the AT&T calling card on it (``text`` texture); everything else is shipped.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.timing import cpu_model  # noqa: E402

CASES = {"blocks": ("demo", "blocks", 8, 1), "soldier": ("demo", "soldier", 16, 2),
         "curved": ("curved", "soldier", 16, 2)}
FAMILIES = ("pseudo-random", "permuted", "sinuous", "designed")
REFERENCE = ("pseudo-random", 32)


def scene_file(name: str, folder: Path) -> str:
    """The scene to load: shipped, or ``blocks`` with a printed screen."""
    if name != "blocks":
        return name
    doc = json.loads((ROOT / "resources" / "scenes" / "blocks.json").read_text())
    doc["objects"][0]["texture"] = {"kind": "text", "text": "AT&T", "albedo": 0.85, "ink": 0.04}
    path = folder / "blocks.json"
    path.write_text(json.dumps(doc))
    return str(path)


def plane_scene(depth_mm: float, folder: Path) -> str:
    """A uniform screen ``depth_mm`` in front of the focal plane, nothing else."""
    doc = {"schema": "sac-scene", "schema_version": 1, "name": "plane",
           "description": "a uniform screen off the focal plane",
           "objects": [{"type": "plane", "name": "screen", "center_mm": [0, 0, float(depth_mm)],
                        "size_mm": [300, 300], "texture": {"kind": "constant", "albedo": 0.85},
                        "role": "target"}], "target": "screen"}
    path = folder / f"plane_{depth_mm:+.0f}.json"
    path.write_text(json.dumps(doc))
    return str(path)


def design_options(calibration, depth_range, trials, tile_px, cameras):
    from engine.patterns.designer import design_for_rig

    return design_for_rig(calibration, depth_range_mm=depth_range, trials=trials, tile_px=tile_px,
                          cameras=cameras)


def run_once(rig, calibration, *, family, trials, tile_px, margin_px, seed, options):
    from engine.demo.acquire import confocal_run
    from engine.pipeline.products import make_products, single_view

    listener = confocal_run(rig, calibration, family=family, trials=trials, tile_px=tile_px,
                            margin_px=margin_px, seed=seed, **options)
    products = make_products(listener)
    cam = products.camera
    return (single_view(products.confocal["normalized"], cam), single_view(products.floodlit, cam),
            listener.patterns)


def figures(C, F, truth, *, edge_mm):
    from engine.demo.figures import contrast_masks, erode, ncc

    # borders eroded on the floodlit's validity, then the pixels the family extracted (a
    # one-set design leaves its margins out: eroding those holes would leave nothing)
    valid = erode(F.valid, 3) & C.valid
    score = ncc(C.image, truth.target_image, valid)
    on, off = contrast_masks(F.image, F.valid, truth, off_min_mm=edge_mm)
    on, off = on & C.valid, off & C.valid
    c = C.image / np.where(on | off, F.image, 1.0)
    spread = float(c[off].std() / c[on].mean()) if off.any() and on.any() else float("nan")
    return score, spread


def mean_se(values):
    v = np.asarray(values, float)
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0


def quality(case: str, trials_list, seeds, folder: Path, *, design_cameras: str, sheet: list):
    from engine.demo.hotspot import hot_spot_edge_mm
    from engine.devices.simulated import SimulatedRig
    from engine.sim.truth import ground_truth

    rig_name, scene, tile_px, margin_px = CASES[case]
    rigs = {s: SimulatedRig(rig_name, scene_file(scene, folder), seed=s) for s in seeds}
    calibration = rigs[seeds[0]].calibration_truth()
    cam = calibration.central_camera()
    truth = ground_truth(rigs[seeds[0]].bench, camera=cam)
    depths = truth.depth_mm[np.isfinite(truth.depth_mm)]
    depth_range = (min(-1.0, float(depths.min())), max(1.0, float(depths.max())))
    edge = hot_spot_edge_mm(calibration, cam, tile_px=tile_px, margin_px=margin_px)
    cameras = None if design_cameras == "all" else [cam]
    print(f"\n## {case}: rig {rig_name}, scene {scene}, tiles {tile_px} px, margin {margin_px} px, "
          f"camera {cam}, depths {depth_range[0]:.0f}:{depth_range[1]:.0f} mm, hot-spot edge "
          f"{edge:.1f} mm, seeds {','.join(map(str, seeds))}")
    results = {}
    for family in FAMILIES:
        for T in trials_list:
            options = {}
            if family == "designed":
                design = design_options(calibration, depth_range, T, tile_px, cameras)
                options = design.options
            scores, spreads = [], []
            for s in seeds:
                C, F, _ = run_once(rigs[s], calibration, family=family, trials=T, tile_px=tile_px,
                                   margin_px=margin_px, seed=s, options=options)
                score, spread = figures(C, F, truth, edge_mm=edge)
                scores.append(score)
                spreads.append(spread)
                if T == 12 and s == seeds[0] and family in ("pseudo-random", "designed"):
                    sheet.append((f"{case} {family} 12", C))
            results[family, T] = (mean_se(scores), mean_se(spreads))
            extra = (f"  colours {design.colours}, share {design.same_colour_share:.3f}, "
                     f"exact at {design.exact_trials}") if family == "designed" else ""
            (n, n_se), (r, r_se) = results[family, T]
            print(f"| {family:13s} | {T:3d} | {n:.4f} ± {n_se:.4f} | {r:.4f} ± {r_se:.4f} |{extra}",
                  flush=True)
        if family == REFERENCE[0]:
            sheet.append((f"{case} truth", truth.target_image))
    ref_ncc, ref_spread = results[REFERENCE][0][0], results[REFERENCE][1][0]
    print(f"trials to match {REFERENCE[1]} pseudo-random (NCC {ref_ncc:.4f}, spread {ref_spread:.4f}):")
    for family in FAMILIES:
        by_ncc = next((T for T in trials_list if results[family, T][0][0] >= ref_ncc), None)
        by_spread = next((T for T in trials_list if results[family, T][1][0] <= ref_spread), None)
        print(f"  {family:13s}: NCC {by_ncc or '> ' + str(trials_list[-1])}, "
              f"spread {by_spread or '> ' + str(trials_list[-1])}")


def check_prediction(trials: int, seeds, folder: Path, *, depths=(-20.0, 15.0, 35.0, 60.0, -70.0)):
    """Predicted vs measured relative residual on uniform planes (demo rig, range -40:40)."""
    from engine.demo.figures import erode
    from engine.devices.simulated import SimulatedRig
    from engine.patterns.designer import predicted_residual

    calibration = SimulatedRig("demo", "screen").calibration_truth()
    cam = calibration.central_camera()
    design = design_options(calibration, (-40.0, 40.0), trials, 16, [cam])
    print(f"\n## prediction: demo rig, camera {cam}, 16 px tiles, margin 2, {trials} trials, range "
          f"-40:40 mm ({design.colours} colours, share {design.same_colour_share:.3f}); uniform "
          f"plane at each depth; relative residual C / ((1 - f) F): mean and sd over the pixels")
    print("| depth mm | in range | family | predicted mean | measured mean ± SE | predicted sd | measured sd ± SE | r(pred, meas) |")
    for depth in depths:
        rigs = {s: SimulatedRig("demo", plane_scene(depth, folder), seed=s) for s in seeds}
        for family in ("designed", "pseudo-random"):
            rows = []
            for s in seeds:
                C, F, seq = run_once(rigs[s], calibration, family=family, trials=trials, tile_px=16,
                                     margin_px=2, seed=s,
                                     options=design.options if family == "designed" else {})
                pred = predicted_residual(seq, calibration, depth, camera=cam)
                meas = C.image / ((1.0 - seq.fill) * np.where(F.valid, F.image, np.nan))
                use = erode(F.valid, 8) & C.valid & np.isfinite(pred) & np.isfinite(meas)
                p, m = pred[use].astype(float), meas[use].astype(float)
                corr = float(np.corrcoef(p, m)[0, 1]) if p.std() > 0 else float("nan")
                rows.append((p.mean(), m.mean(), p.std(), m.std(), corr))
            rows = np.array(rows)
            pm, mm, ps, ms, cr = (mean_se(rows[:, k]) for k in range(5))
            inside = "yes" if -40 <= depth <= 40 else "no"
            print(f"| {depth:+6.0f} | {inside:3s} | {family:13s} | {pm[0]:+.4f} | {mm[0]:+.4f} ± {mm[1]:.4f} | "
                  f"{ps[0]:.4f} | {ms[0]:.4f} ± {ms[1]:.4f} | {cr[0]:.2f} |", flush=True)


def write_sheet(path: Path, sheet) -> None:
    from engine.demo.outputs import contact_sheet, display
    from engine.imageio import write_png

    tiles = [(label, display(img)) for label, img in sheet]
    write_png(path, contact_sheet(tiles, columns=3, size_px=320))
    print(f"\ncontact sheet: {path}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="blocks,soldier,curved")
    p.add_argument("--trials", default="8,12,16,24,32")
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--design-cameras", default="central", choices=("central", "all"))
    p.add_argument("--check", action="store_true", help="predicted vs measured residual")
    p.add_argument("--check-trials", type=int, default=12)
    p.add_argument("--no-quality", action="store_true")
    p.add_argument("--sheet", default=None, help="contact sheet PNG of the 12-trial images")
    args = p.parse_args()
    os.environ.setdefault("OPENCV_NUM_THREADS", "1")
    seeds = [int(s) for s in args.seeds.split(",")]
    trials_list = [int(t) for t in args.trials.split(",")]
    print(f"CPU: {cpu_model()}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("| family | T | NCC with truth (mean ± SE) | off-plane spread (mean ± SE) |")
    sheet: list = []
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_quality:
            for case in args.cases.split(","):
                quality(case, trials_list, seeds, Path(tmp), design_cameras=args.design_cameras,
                        sheet=sheet)
        if args.check:
            check_prediction(args.check_trials, seeds, Path(tmp))
    if args.sheet and sheet:
        write_sheet(Path(args.sheet), sheet)
    return 0


if __name__ == "__main__":
    sys.exit(main())

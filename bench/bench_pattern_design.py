"""Quality per trial of every pattern family, and the designed family's prediction (issue 25).

For each case (rig, scene, tiles), family, trial count T and seed, a floodlit step plus T
trials on the simulated bench, the reference camera's normalised confocal image and:

- NCC with the simulator's unoccluded on-plane truth (the target's albedo, ``ground_truth``),
  the demo's ``soldier_correlation`` figure, and NCC with the seen truth (the albedo where the
  camera sees the target on the plane, 0 where an occluder hides it: what a perfect confocal
  image shows), both over the pixels every family of the case extracted;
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


def run_once(rig, calibration, *, family, trials, tile_px, margin_px, seed, options, probe=False):
    """(C, F, patterns, blur): the reference camera's normalised confocal view and floodlit
    view; ``probe``: after the floodlit, the reference camera's coaxial probe and pattern probe
    (measured share and blur; ``blur`` its fitted (sigma cols, rows) px, else None);
    ``probe="flatten"``: C divided by the on-plane gain that blur predicts (``on_plane_gain``)."""
    from engine.demo.acquire import confocal_run
    from engine.pipeline.products import make_products, single_view

    cam = calibration.central_camera()
    coaxial = (calibration.cameras[cam].coaxial_with,) if probe else False
    listener = confocal_run(rig, calibration, family=family, trials=trials, tile_px=tile_px,
                            margin_px=margin_px, seed=seed, coaxial_probe=coaxial, **options)
    products = make_products(listener)
    blur = listener.accumulator.coaxial_blur_px[cam] if probe else None
    C = single_view(products.confocal["normalized"], cam)
    if probe == "flatten":   # divided by the on-plane gain the measured blur predicts
        from engine.recon.estimate import Estimate
        from engine.recon.estimators import on_plane_gain

        acc = listener.accumulator
        gain = on_plane_gain(acc.coaxial_parts()[0][cam], acc.realised_fill())
        ok = C.valid & (gain > 0.05)
        C = Estimate(np.where(ok, C.image / np.where(ok, gain, 1.0), 0.0), ok, C.saturated)
    return C, single_view(products.floodlit, cam), listener.patterns, blur


def figures(C, F, truth, *, edge_mm, pixels, tile_px):
    """(NCC with the unoccluded truth, NCC with the seen truth, off-plane spread, on-plane tile
    ripple) over ``pixels``, the pixels every family of the case extracted (``common_pixels``)."""
    from engine.demo.figures import contrast_masks, ncc

    score = ncc(C.image, truth.target_image, pixels)
    # what a perfect confocal image shows: the target where the camera sees it on the plane,
    # nothing where an occluder hides it (the unoccluded truth there rewards off-plane glow)
    seen = np.where(truth.on_plane(tolerance_mm=1.0) & truth.target_visible, truth.target_image, 0.0)
    seen_score = ncc(C.image, seen, pixels)
    on, off = contrast_masks(F.image, F.valid, truth, off_min_mm=edge_mm)
    on, off = on & pixels, off & pixels
    c = C.image / np.where(on | off, F.image, 1.0)
    spread = float(c[off].std() / c[on].mean()) if off.any() and on.any() else float("nan")
    return score, seen_score, spread, tile_ripple(c, on, tile_px)


def tile_ripple(ratio, on, tile_px: int) -> float:
    """sd over the positions in a tile of the mean on-plane C / F there, over its mean: a
    fixed grid under blur makes the on-plane gain periodic with the tiles (a pixel near a tile
    edge loses light to the neighbour, dark in half its trials); shifted grids average it."""
    r, c = np.nonzero(on)
    pos = (r % tile_px) * tile_px + c % tile_px
    count = np.bincount(pos, minlength=tile_px ** 2)
    means = np.bincount(pos, ratio[r, c], minlength=tile_px ** 2)[count > 0] / count[count > 0]
    return float(means.std() / means.mean())


def common_pixels(runs) -> np.ndarray:
    """The pixels every run extracted, borders eroded on the floodlit's validity (a one-set
    design leaves its margins out: every family is measured over the same pixels)."""
    from engine.demo.figures import erode

    pixels = None
    for C, F in runs:
        here = erode(F.valid, 3) & C.valid
        pixels = here if pixels is None else pixels & here
    return pixels


def mean_se(values):
    v = np.asarray(values, float)
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else 0.0


def quality(case: str, trials_list, seeds, folder: Path, *, design_cameras: str, sheet: list,
            probe=False):
    from engine.demo.hotspot import hot_spot_edge_mm
    from engine.devices.simulated import SimulatedBench
    from engine.sim.truth import ground_truth

    rig_name, scene, tile_px, margin_px = CASES[case]
    rigs = {s: SimulatedBench(rig_name, scene_file(scene, folder), seed=s) for s in seeds}
    calibration = rigs[seeds[0]].calibration_truth()
    cam = calibration.central_camera()
    truth = ground_truth(rigs[seeds[0]].renderer, camera=cam)
    depths = truth.depth_mm[np.isfinite(truth.depth_mm)]
    depth_range = (min(-1.0, float(depths.min())), max(1.0, float(depths.max())))
    edge = hot_spot_edge_mm(calibration, cam, tile_px=tile_px, margin_px=margin_px)
    cameras = None if design_cameras == "all" else [cam]
    print(f"\n## {case}: rig {rig_name}, scene {scene}, tiles {tile_px} px, margin {margin_px} px, "
          f"camera {cam}, depths {depth_range[0]:.0f}:{depth_range[1]:.0f} mm, hot-spot edge "
          f"{edge:.1f} mm, seeds {','.join(map(str, seeds))}" + (
              "; every family with the reference camera's coaxial and pattern probes, C divided "
              "by the on-plane gain the measured blur predicts" if probe else ""))
    runs = {}
    for family in FAMILIES:
        for T in trials_list:
            options = {}
            if family == "designed":
                design = design_options(calibration, depth_range, T, tile_px, cameras)
                options = design.options
                print(f"designed {T}: colours {design.colours}, share "
                      f"{design.same_colour_share:.3f}, {design.sets} set(s), exact at "
                      f"{design.exact_trials}", flush=True)
            for s in seeds:
                C, F, _, _ = run_once(rigs[s], calibration, family=family, trials=T,
                                      tile_px=tile_px, margin_px=margin_px, seed=s, options=options,
                                      probe=probe)
                runs[family, T, s] = (C, F)
                if T == 12 and s == seeds[0] and family in ("pseudo-random", "designed"):
                    sheet.append((f"{case} {family} 12", C))
        if family == REFERENCE[0]:
            sheet.append((f"{case} truth", truth.target_image))
    pixels = common_pixels(runs.values())
    print(f"pixels measured (every family extracted them): {int(pixels.sum())} of {pixels.size}")
    print("| family | T | NCC unoccluded truth | NCC seen truth | off-plane spread | on-plane tile ripple |")
    results = {}
    for family in FAMILIES:
        for T in trials_list:
            rows = np.array([figures(*runs[family, T, s], truth, edge_mm=edge, pixels=pixels,
                                     tile_px=tile_px) for s in seeds])
            results[family, T] = tuple(mean_se(rows[:, k]) for k in range(4))
            cells = " | ".join(f"{m:.4f} ± {e:.4f}" for m, e in results[family, T])
            print(f"| {family:13s} | {T:3d} | {cells} |", flush=True)
    ref = [results[REFERENCE][k][0] for k in range(3)]
    print(f"trials to match {REFERENCE[1]} pseudo-random (NCC {ref[0]:.4f}, NCC seen {ref[1]:.4f}, "
          f"spread {ref[2]:.4f}):")
    for family in FAMILIES:
        def first(k, better):
            T = next((T for T in trials_list if better(results[family, T][k][0], ref[k])), None)
            return T or "> " + str(trials_list[-1])
        print(f"  {family:13s}: NCC {first(0, float.__ge__)}, NCC seen {first(1, float.__ge__)}, "
              f"spread {first(2, float.__le__)}")


def check_prediction(trials: int, seeds, folder: Path, *, depths=(-20.0, 15.0, 35.0, 60.0, -70.0)):
    """Predicted vs measured relative residual on uniform planes (demo rig, range -40:40)."""
    from engine.demo.figures import erode
    from engine.devices.simulated import SimulatedBench
    from engine.patterns.designer import predicted_residual

    calibration = SimulatedBench("demo", "screen").calibration_truth()
    cam = calibration.central_camera()
    design = design_options(calibration, (-40.0, 40.0), trials, 16, [cam])
    print(f"\n## prediction: demo rig, camera {cam}, 16 px tiles, margin 2, {trials} trials, range "
          f"-40:40 mm ({design.colours} colours, share {design.same_colour_share:.3f}); uniform "
          f"plane at each depth; relative residual C / ((1 - f) F): mean and sd over the pixels")
    print("measured with the reference camera's coaxial probe and pattern probe (its share and "
          "blur); predicted sharp, and through the blur the pattern probe fitted on that plane")
    print("| depth mm | in range | family | blur px | predicted mean sharp / blurred | measured mean ± SE "
          "| predicted sd sharp / blurred | measured sd ± SE | r(pred blurred, meas) |")
    for depth in depths:
        rigs = {s: SimulatedBench("demo", plane_scene(depth, folder), seed=s) for s in seeds}
        for family in ("designed", "pseudo-random"):
            rows = []
            for s in seeds:
                C, F, seq, blur = run_once(rigs[s], calibration, family=family, trials=trials,
                                           tile_px=16, margin_px=2, seed=s, probe=True,
                                           options=design.options if family == "designed" else {})
                sharp = predicted_residual(seq, calibration, depth, camera=cam)
                pred = predicted_residual(seq, calibration, depth, camera=cam, blur_px=blur)
                meas = C.image / ((1.0 - seq.fill) * np.where(F.valid, F.image, np.nan))
                use = (erode(F.valid, 8) & C.valid & np.isfinite(pred) & np.isfinite(sharp)
                       & np.isfinite(meas))
                q, p, m = sharp[use].astype(float), pred[use].astype(float), meas[use].astype(float)
                corr = float(np.corrcoef(p, m)[0, 1]) if p.std() > 0 else float("nan")
                rows.append((q.mean(), p.mean(), m.mean(), q.std(), p.std(), m.std(), corr, blur[0]))
            rows = np.array(rows)
            qm, pm, mm, qs, ps, ms, cr, bl = (mean_se(rows[:, k]) for k in range(8))
            inside = "yes" if -40 <= depth <= 40 else "no"
            print(f"| {depth:+6.0f} | {inside:3s} | {family:13s} | {bl[0]:.2f} | {qm[0]:+.4f} / {pm[0]:+.4f} | "
                  f"{mm[0]:+.4f} ± {mm[1]:.4f} | {qs[0]:.4f} / {ps[0]:.4f} | {ms[0]:.4f} ± {ms[1]:.4f} | "
                  f"{cr[0]:.2f} |", flush=True)


def write_sheet(path: Path, sheet) -> None:
    from engine.demo.outputs import contact_sheet, display
    from engine.imageio import write_png

    panels = [(label, u8, 0.0, white) for label, (u8, white) in
              ((label, display(img)) for label, img in sheet)]
    write_png(path, contact_sheet(panels, columns=3, tile_px=320))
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
    p.add_argument("--flatten", action="store_true",
                   help="every family probed (coaxial + pattern probe), C over its on-plane gain")
    p.add_argument("--sheet", default=None, help="contact sheet PNG of the 12-trial images")
    args = p.parse_args()
    os.environ.setdefault("OPENCV_NUM_THREADS", "1")
    seeds = [int(s) for s in args.seeds.split(",")]
    trials_list = [int(t) for t in args.trials.split(",")]
    print(f"CPU: {cpu_model()}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    sheet: list = []
    with tempfile.TemporaryDirectory() as tmp:
        if not args.no_quality:
            for case in args.cases.split(","):
                quality(case, trials_list, seeds, Path(tmp), design_cameras=args.design_cameras,
                        sheet=sheet, probe="flatten" if args.flatten else False)
        if args.check:
            check_prediction(args.check_trials, seeds, Path(tmp))
    if args.sheet and sheet:
        write_sheet(Path(args.sheet), sheet)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Where the normalised estimator's seed-to-seed spread on ``blocks`` comes from (issue 20's Show).

``bench/bench_off_plane.py`` splits the normalised off-plane residual into ``U``, the all-trials
mean less what the fill model expects of it, and a differential part (``docs/estimators.md``,
"Seed-to-seed spread"). At an off-plane point the all-trials mean is what its rays see of the
sequence's *duty map* ``d(x)`` (each pattern pixel's lit share over the trials), so ``U`` is the
duty of the pixels those rays land on against the grid's mean. The renderer is linear in light,
so that is measurable without knowing where the rays land: show ``d`` itself as one grey
projector frame (``linear_light_codes``) and read, per camera, the off-plane mean of
``(R - mean(d) F) / (1 - s)`` over the on-plane ``(1 - f) F`` (``R`` the rectified grey frame, ``F``
the floodlit, ``s = 1/M``): the predicted ``U``, one frame per sequence instead of its trials.

    PYTHONPATH=. python bench/bench_duty_term.py [--seeds 0 1 ...] [--trials 128]
        [--families pseudo-random random-tiles sinuous] [--compare runs.jsonl ...]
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
from engine.demo.figures import contrast_masks, hot_spot_edge_mm  # noqa: E402
from engine.devices.simulated import SimulatedBench  # noqa: E402
from engine.patterns.sequence import generate  # noqa: E402
from engine.pipeline.frames import PlanFrames  # noqa: E402
from engine.pipeline.listener import ConfocalListener  # noqa: E402
from engine.pipeline.products import linear_light_codes  # noqa: E402
from engine.projection.compose import compose_projector_frame  # noqa: E402
from engine.sim.truth import ground_truth  # noqa: E402
from bench_off_plane import BLOCKS  # noqa: E402
from timing import cpu_model  # noqa: E402


def predicted_duty_term(seed: int, family: str, trials: int) -> list[float]:
    """(cameras,) the predicted ``U`` of ``family`` on seed ``seed``'s blocks scene."""
    bench = SimulatedBench("demo", "blocks", seed=seed)
    calib = bench.calibration_truth()
    bench.camera.open()
    patterns = generate(shape_rc=calib.ref_shape_rc, seed=seed, family=family,
                        **{**BLOCKS, "trials": trials})
    duty = np.zeros(calib.ref_shape_rc, np.float64)
    extracted = np.zeros(calib.ref_shape_rc, bool)
    for t in range(len(patterns)):
        lit, extract = patterns.trial(t)
        duty += lit
        extracted |= extract
    duty /= len(patterns)
    step = next(s for s in Plan.for_patterns(patterns, floodlit=True).steps() if s.kind == "floodlit")
    views = {}
    for name, frame in (("floodlit", PlanFrames(calib, patterns)(step)),
                        ("duty", compose_projector_frame(linear_light_codes(duty.astype(np.float32), calib), calib))):
        listener = ConfocalListener(calib, patterns)
        bench.projector.show(frame, frame_id=step.frame_id)
        listener.on_frame(step, bench.camera.capture().image)
        views[name] = listener.accumulator.floodlit()
        listener.close()
    F, R = views["floodlit"], views["duty"]
    radius = patterns.correlation_radius_px
    reach = dict(tile_px=BLOCKS["tile_px"], margin_px=BLOCKS["margin_px"]) if radius is None \
        else dict(tile_px=radius, margin_px=0)
    share = 1.0 / len(calib.projectors)
    fill = duty.mean()
    out = []
    for k in range(len(calib.cameras)):
        edge_mm = hot_spot_edge_mm(calib, k, q_max=0.0, **reach)
        on, off = contrast_masks(F.image[k], F.valid[k] & R.valid[k] & extracted, ground_truth(bench.renderer, camera=k),
                                 off_min_mm=edge_mm)
        U = (R.image[k] - fill * F.image[k]) / (1 - share)
        out.append(float(U[off].mean() / ((1 - fill) * F.image[k][on].mean())))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    ap.add_argument("--trials", type=int, default=128)
    ap.add_argument("--families", nargs="+", default=["pseudo-random", "random-tiles", "sinuous"])
    ap.add_argument("--compare", type=Path, nargs="*", default=[],
                    help="bench_off_plane.py --json files: print their measured duty term beside")
    args = ap.parse_args()
    measured = {}
    for path in args.compare:
        for line in path.read_text().splitlines():
            r = json.loads(line)
            if "duty" in r:
                measured[(r["seed"], r["family"], r["trials"])] = 100 * np.mean(r["duty"])
    started = time.perf_counter()
    pairs = []
    for seed in args.seeds:
        for family in args.families:
            predicted = 100 * np.mean(predicted_duty_term(seed, family, args.trials))
            seen = measured.get((seed, family, args.trials))
            text = "" if seen is None else f", measured {seen:+.3f}%"
            if seen is not None:
                pairs.append((predicted, seen))
            print(f"seed {seed} {family:13s} ({args.trials} trials): predicted duty term {predicted:+.3f}%"
                  f"{text} (mean of the cameras, % of the on-plane signal)", flush=True)
    if len(pairs) > 2:
        p, m = np.array(pairs).T
        print(f"predicted vs measured over {len(pairs)} runs: correlation {np.corrcoef(p, m)[0, 1]:.3f}, "
              f"rms difference {np.sqrt(np.mean((p - m) ** 2)):.3f}%, rms measured {np.sqrt(np.mean(m ** 2)):.3f}%")
    print(f"{time.perf_counter() - started:.0f} s on {cpu_model()}")


if __name__ == "__main__":
    main()

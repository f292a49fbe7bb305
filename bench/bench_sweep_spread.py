"""The tilted-plane sweep's figures over seeds and over the demo rig's two equally central
cameras: where tests/sweep/test_sweep.py takes its limits from.

    PYTHONPATH=. python bench/bench_sweep_spread.py [--seeds 1,2,3,4,5,6] [--cameras 9,10]

Runs the test's sweep (same scene, depths, pattern and trials) for each seed, with the figures'
camera forced to each of the cameras given (cameras 9 and 10 are equally near the aperture
centre; before ``first_extreme`` BLAS rounding chose between them, so both are what other
machines computed), and prints per run: median / 90th / 99th percentile depth error and bias on
confident pixels, the confident fraction, the parabola's median error over the peak sample's,
the beyond-range depth rate and mean confidence ratio, and the exact-zero check on the part the
camera sees empty. Each run is a full sweep (about 25 s of CPU).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "sweep"))
import test_sweep as T  # noqa: E402  (the test's scene, depths and options)
from timing import cpu_model  # noqa: E402

from engine.calib.structure import Calibration  # noqa: E402
from engine.cli.main import main as sac  # noqa: E402
from engine.sim.load import make_renderer  # noqa: E402
from engine.sim.truth import ground_truth  # noqa: E402
from engine.sweep.stack import read_stack  # noqa: E402


def figures(out: Path, scene: Path, seed: int) -> dict:
    renderer = make_renderer("demo", str(scene), seed=seed)
    truth = ground_truth(renderer).depth_mm
    report = json.loads((out / "sweep.json").read_text())
    depth = cv2.imread(str(out / "depth-map.tif"), cv2.IMREAD_UNCHANGED)
    conf = cv2.imread(str(out / "confidence.tif"), cv2.IMREAD_UNCHANGED)
    stack = read_stack(out / "stack.tif")
    lo, hi, step = T.LO, T.HI, T.STEP
    fwhm = report["band"]["predicted_fwhm_mm"]
    in_range = np.isfinite(truth) & (truth > lo + step) & (truth < hi - step)
    confident = in_range & np.isfinite(depth)
    err = np.abs(depth[confident] - truth[confident])
    peak = T.DEPTHS[np.argmax(np.where(np.isfinite(stack), stack, -np.inf), axis=0)]
    beyond = np.isfinite(truth) & (truth > hi + fwhm / 2)
    seen = np.zeros(truth.shape, bool)
    for focal in T.DEPTHS:
        seen |= np.isfinite(ground_truth(renderer, camera=report["camera"], focal_depth_mm=float(focal)).depth_mm)
    nothing = cv2.erode((~seen).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    return {"camera": report["camera"], "median": np.median(err), "p90": np.percentile(err, 90),
            "p99": np.percentile(err, 99), "bias": np.median(depth[confident] - truth[confident]),
            "confident": confident.sum() / in_range.sum(),
            "gain": np.median(err) / np.median(np.abs(peak[confident] - truth[confident])),
            "beyond_depth": np.mean(np.isfinite(depth[beyond])),
            "beyond_conf": np.mean(conf[beyond]) / np.mean(conf[in_range]),
            "nothing_nonzero": int(np.count_nonzero(conf[nothing]))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", default="1,2,3,4,5,6")
    parser.add_argument("--cameras", default="9,10")
    args = parser.parse_args()
    print(f"{cpu_model()}; the limits of tests/sweep/test_sweep.py in brackets")
    print("seed cam  median[1.05] p90[2.4] p99[6.4] bias[0.3] confident[>0.9] gain[0.9] "
          "beyond-depth[0.05] beyond-conf[0.25] nothing!=0[0]")
    with tempfile.TemporaryDirectory() as work:
        scene = Path(work) / "tilted.json"
        scene.write_text(json.dumps(T.SCENE))
        for seed in (int(s) for s in args.seeds.split(",")):
            for camera in (int(c) for c in args.cameras.split(",")):
                Calibration.central_camera = lambda self, camera=camera: camera  # this run's view
                out = Path(work) / f"s{seed}c{camera}"
                options = list(T.ARGS)
                options[options.index("--seed") + 1] = str(seed)
                assert sac(["sweep", *options, "--scene", str(scene),
                            f"--depths={T.LO:g}:{T.HI:g}:{T.STEP:g}", "--trials", str(T.TRIALS),
                            "--out", str(out)]) == 0
                f = figures(out, scene, seed)
                print(f"{seed:4d} {f['camera']:3d}  {f['median']:12.3f} {f['p90']:8.3f} {f['p99']:8.2f} "
                      f"{f['bias']:+9.3f} {f['confident']:15.3f} {f['gain']:9.3f} "
                      f"{f['beyond_depth']:18.4f} {f['beyond_conf']:17.3f} {f['nothing_nonzero']:13d}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

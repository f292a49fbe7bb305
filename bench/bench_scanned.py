"""The scanned aperture of `sac demo --scene blocks`: holes and the tile grid, one pass vs three.

Runs the demo's Nipkow scan (multispot at the spacing the scene's depth range needs,
``engine.demo.run.scan_recipe``: 16 px tiles, 2 px margins) with ``passes`` 1 and 3 and prints,
for the reference camera: the share of the pixels the camera sees that have no value (never
extracted), and the tile-grid peak (issue 20: power at the tile frequency over the 95th
percentile of the other frequencies, harmonics excluded, rows and columns;
``bench_tile_grid.grid_peak_over_spectrum``), also for each seed's camera-seen pixels.

    PYTHONPATH=. python bench/bench_scanned.py [--seeds 0 1] [--passes 1 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench_tile_grid import grid_peak_over_spectrum  # noqa: E402
from engine.demo.acquire import confocal_run  # noqa: E402
from engine.demo.run import SCAN, scan_recipe  # noqa: E402
from engine.devices.simulated import SimulatedBench  # noqa: E402
from engine.pipeline.products import make_products, single_view  # noqa: E402
from engine.sim.truth import ground_truth  # noqa: E402
from timing import cpu_model  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--passes", type=int, nargs="+", default=[1, 3])
    args = ap.parse_args()
    started = time.perf_counter()
    for seed in args.seeds:
        rig = SimulatedBench("demo", "blocks", seed=seed)
        calib = rig.calibration_truth()
        cam = calib.central_camera()
        recipe = scan_recipe(calib, cam, ground_truth(rig.renderer))
        for passes in args.passes:
            listener = confocal_run(rig, calib, seed=seed, **{**recipe, "passes": passes})
            products = make_products(listener, estimators=("scanned",), estimator="scanned")
            S = single_view(products.confocal["scanned"], cam)
            seen = listener.plan.valid[cam]
            holes = float(np.mean(~S.valid[seen]))
            peak = grid_peak_over_spectrum(S.image, tile_px=SCAN["tile_px"], valid=S.valid)
            print(f"blocks seed {seed}, multispot s={recipe['spacing_tiles']}, passes {passes} "
                  f"({len(listener.patterns)} trials): no value at {100 * holes:.2f}% of the pixels "
                  f"camera {cam} sees; tile-grid peak rows {peak['rows']:.2f} cols {peak['cols']:.2f} "
                  "(x the 95th percentile of the image's own spectrum)")
    print(f"{time.perf_counter() - started:.0f} s on {cpu_model()}")


if __name__ == "__main__":
    main()

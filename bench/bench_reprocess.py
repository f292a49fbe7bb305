"""``sac reprocess`` on a 16-depth sweep: wall time serially (one process replaying depth after
depth) against a local Dask cluster of 2 worker processes, in one run, with the CPU model; and
the two stores compared bit for bit.

    python bench/bench_reprocess.py [--depths 16] [--trials 8] [--workers 2] [--keep DIR]

The sweep is acquired first on the simulated demo bench (relief scene); its acquisition is not
timed. The cluster's wall time is given with and without starting it (worker processes import
the engine once).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from timing import cpu_model


def serial(sweep, out) -> float:
    """The serial replay: every depth by session_cross_sections, then the same store."""
    from engine.sweep.depth_map import peak_depth
    from engine.sweep.reconstruct import session_cross_sections
    from engine.sweep.volume import sweep_writer, write_depth_images

    start = time.perf_counter()
    slices = [session_cross_sections(f) for f in sweep.folders]
    stack = np.stack([s[0] for s in slices])
    fill = slices[0][2]["fill"]
    cal = sweep.calibration
    with sweep_writer(out, sweep.depths_mm, px_mm=cal.ref_px_mm, shape_rc=cal.ref_shape_rc,
                      attrs={"estimator": "normalized"}) as writer:
        writer.write("", stack)
        writer.write("sap", np.stack([s[1] for s in slices]))
        write_depth_images(writer, peak_depth(stack, sweep.depths_mm, on_plane=1 - fill,
                                              min_confidence=0.3))
        writer.commit()
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--depths", type=int, default=16)
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--keep", default=None, help="folder to keep the sweep and stores in")
    args = parser.parse_args(argv)

    from distributed import LocalCluster

    from engine.cli.main import main as sac
    from engine.omezarr.read import open_volume
    from engine.volumes.reprocess import reprocess, sweep_sessions

    root = Path(args.keep or tempfile.mkdtemp(prefix="bench-reprocess-"))
    sweep_dir = root / "sweep"
    if not (sweep_dir / "sweep.json").exists():
        lo = -3 * (args.depths // 2)
        assert sac(["sweep", "--rig", "demo", "--scene", "relief", "--trials", str(args.trials),
                    "--tile-px", "16", "--margin-px", "2",
                    f"--depths={lo}:{lo + 3 * (args.depths - 1)}:3", "--quiet",
                    "--out", str(sweep_dir)]) == 0
    sweep = sweep_sessions(sweep_dir)
    t_serial = serial(sweep, root / "serial.ome.zarr")

    start = time.perf_counter()
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    t_start = time.perf_counter() - start
    try:
        from distributed import Client

        with Client(cluster) as client:          # warm the workers: import the engine once
            client.run(lambda: __import__("engine.sweep.reconstruct"))
        start = time.perf_counter()
        reprocess(sweep, root / "dask.ome.zarr", estimator="normalized",
                  scheduler=cluster.scheduler_address)
        t_dask = time.perf_counter() - start
    finally:
        cluster.close()

    a, b = open_volume(root / "serial.ome.zarr"), open_volume(root / "dask.ome.zarr")
    same = all(np.array_equal(a.images[n].read().view(np.uint32), b.images[n].read().view(np.uint32))
               for n in a.images)
    print(f"CPU: {cpu_model()}")
    print(f"sweep: {sweep.depths_mm.size} depths x {sweep.trials} trials, reference grid "
          f"{sweep.calibration.ref_shape_rc[0]}x{sweep.calibration.ref_shape_rc[1]}")
    print(f"serial replay:            {t_serial:7.2f} s")
    print(f"dask, {args.workers} workers (warm):   {t_dask:7.2f} s   serial / dask = {t_serial / t_dask:.2f}")
    print(f"dask incl. cluster start: {t_dask + t_start:7.2f} s   serial / dask = "
          f"{t_serial / (t_dask + t_start):.2f}")
    print(f"stores equal bit for bit: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

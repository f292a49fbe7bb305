"""``sac reprocess SWEEP``: replay a sweep's depths with another estimator or a subset of its
trials, as parallel Dask tasks, into an OME-Zarr store (``engine.volumes.reprocess``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from engine.cli.explain import add_command, add_quiet_argument
from engine.cli.numbers import integer, number
from engine.cli.progress import ProgressLine
from engine.errors import SacError


def default_out(sweep: Path, estimator: str, trials: str | None) -> Path:
    """``SWEEP-<estimator>[-trials-A-B].ome.zarr`` beside the sweep folder."""
    span = f"-trials-{trials.replace(':', '-')}" if trials else ""
    return sweep.parent / f"{sweep.name}-{estimator}{span}.ome.zarr"


def _reprocess(args) -> int:
    from engine.omezarr.write import check_target
    from engine.storage.outputs import check_output_folder
    from engine.volumes.reprocess import parse_trials, reprocess, sweep_sessions

    folder = Path(args.sweep)
    out = check_target(Path(args.out) if args.out else default_out(folder, args.estimator, args.trials))
    if folder.resolve() in out.resolve().parents and out.parent.resolve() != folder.resolve():
        raise SacError(f"--out {out} must not lie inside a session of the sweep (sessions are "
                       "never modified)")
    check_output_folder(out.parent, what="folder of --out")
    sweep = sweep_sessions(folder)                    # every session checked before any work
    trials = parse_trials(args.trials, sweep.trials)
    line = ProgressLine(len(sweep.folders), label="reprocess", unit="depths",
                        enabled=not args.quiet)
    report = reprocess(sweep, out, estimator=args.estimator, trials=trials,
                       scheduler=args.scheduler, workers=args.workers,
                       min_confidence=args.min_confidence,
                       on_depth=lambda done, total: line.update(done, total=total))
    print(json.dumps(report))
    print(f"wrote {report['store']} ({report['depths']} depths, {args.estimator}, trials "
          f"{report['trials'][0]}:{report['trials'][1]}); "
          f"{100 * report['confident_fraction']:.0f}% of pixels have a depth", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "reprocess",
                    summary="replay a sweep's depths as parallel Dask tasks into an OME-Zarr store",
                    example=["sac reprocess out/sweep --estimator differential",
                             "sac reprocess out/sweep --estimator normalized --trials 0:8 "
                             "--scheduler tcp://10.0.0.5:8786"],
                    details="Each depth's session is replayed from disk (never modified) by a "
                            "task of its own and written as one chunk of the store; the result "
                            "equals the serial replay bit for bit. --scheduler local starts a "
                            "cluster of --workers processes on this machine; an address uses a "
                            "running dask.distributed scheduler whose workers see the same files.")
    p.add_argument("sweep", help="a sweep folder written by sac sweep")
    p.add_argument("--estimator", default="normalized",
                   choices=("normalized", "differential", "paper_eq"),
                   help="confocal estimator (docs/estimators.md)")
    p.add_argument("--trials", default=None,
                   help="A:B: use trials A to B-1 of every depth (default: all)")
    p.add_argument("--scheduler", default="local",
                   help="'local' or the address of a dask.distributed scheduler (tcp://HOST:PORT)")
    p.add_argument("--workers", type=integer(low=1, high=256), default=2,
                   help="worker processes of the local scheduler")
    p.add_argument("--min-confidence", type=number(low=0.0, high=1.0), default=0.3,
                   help="confidence (units of the on-plane response) below which a pixel has no depth")
    p.add_argument("--out", default=None,
                   help="the store to write (default: SWEEP-ESTIMATOR[-trials-A-B].ome.zarr beside the sweep)")
    add_quiet_argument(p)
    p.set_defaults(func=_reprocess)

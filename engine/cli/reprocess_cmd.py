"""``sac reprocess FOLDER...``: replay sweeps' depths and sessions with another estimator or a
subset of their trials, as parallel Dask tasks, into OME-Zarr stores (``engine.volumes.reprocess``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from engine.cli.explain import add_command, add_quiet_argument
from engine.cli.numbers import integer, number
from engine.cli.progress import ProgressLine
from engine.errors import SacError
from engine.sweep.reconstruct import SWEEP_NAME


def default_out(sweep: Path, estimator: str, trials: str | None) -> Path:
    """``SWEEP-<estimator>[-trials-A-B].ome.zarr`` beside the sweep folder."""
    span = f"-trials-{trials.replace(':', '-')}" if trials else ""
    return sweep.parent / f"{sweep.name}-{estimator}{span}.ome.zarr"


def _outputs(folders: list[Path], args) -> list[Path]:
    """The store of every folder: ``--out`` (one folder only), else ``default_out`` beside it
    or in ``--out-dir``; ``SacError`` if two would collide or one lies in an input folder."""
    if args.out and len(folders) > 1:
        raise SacError(f"--out names one store; with {len(folders)} folders give --out-dir "
                       "(or nothing: each store beside its folder)")
    if args.out:
        return [Path(args.out)]
    outs = [default_out(f, args.estimator, args.trials) for f in folders]
    if args.out_dir:
        outs = [Path(args.out_dir) / out.name for out in outs]
    seen = {}
    for folder, out in zip(folders, outs):
        other = seen.setdefault(out.resolve(), folder)
        if other is not folder:
            raise SacError(f"{other} and {folder} would both be written to {out}: give them "
                           "folders of different names, or reprocess them one at a time")
    return outs


def _check_out(out: Path, folders: list[Path]) -> None:
    """A store never lands in a session (a sweep's own folder is fine) nor on an input."""
    for folder in folders:
        inside = out.resolve() == folder.resolve() or folder.resolve() in out.resolve().parents
        if inside and not ((folder / SWEEP_NAME).is_file() and out.parent.resolve() == folder.resolve()):
            raise SacError(f"--out {out} must not lie inside the session folder {folder} "
                           "(sessions are never modified)")


def _reprocess(args) -> int:
    from engine.omezarr.write import check_target
    from engine.storage.outputs import check_output_folder
    from engine.volumes.reprocess import (Job, SweepSessions, parse_trials, reprocess_all,
                                          reprocess_input)

    folders = [Path(f) for f in args.folders]
    seen = {}
    for folder in folders:
        if seen.setdefault(folder.resolve(), folder) is not folder:
            raise SacError(f"{folder} is listed twice (as {seen[folder.resolve()]} and {folder})")
    outs = [check_target(out) for out in _outputs(folders, args)]
    for out in outs:
        _check_out(out, folders)
        check_output_folder(out.parent, what="folder of the output")
    sources = [reprocess_input(f) for f in folders]   # every session checked before any work
    jobs = [Job(source, out, parse_trials(args.trials, source.trials))
            for source, out in zip(sources, outs)]
    total = sum(len(s.folders) if isinstance(s, SweepSessions) else 1 for s in sources)
    line = ProgressLine(total, label="reprocess", unit="tasks", enabled=not args.quiet)
    reports = reprocess_all(jobs, estimator=args.estimator, scheduler=args.scheduler,
                            workers=args.workers, min_confidence=args.min_confidence,
                            on_task=lambda done, total: line.update(done, total=total))
    for report in reports:
        print(json.dumps(report))
        what = (f"{report['depths']} depths" if "depths" in report else "a session") + \
            f", {args.estimator}, trials {report['trials'][0]}:{report['trials'][1]}"
        depth = (f"; {100 * report['confident_fraction']:.0f}% of pixels have a depth"
                 if "depths" in report else "")
        print(f"wrote {report['store']} ({what}){depth}", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "reprocess",
                    summary="replay sweeps' depths and sessions as parallel Dask tasks into OME-Zarr stores",
                    example=["sac reprocess out/sweep --estimator differential",
                             "sac reprocess out/sweep-a out/sweep-b out/session --out-dir out/again",
                             "sac reprocess out/sweep --estimator normalized --trials 0:8 "
                             "--scheduler tcp://10.0.0.5:8786"],
                    details="Each depth of each sweep and each plain session is replayed from "
                            "disk (never modified) by a task of its own; a depth is written as one "
                            "chunk of its sweep's store, a session as the store sac reconstruct "
                            "--format ome-zarr writes (images.ome.zarr). Every folder of the list "
                            "is checked (missing, not a sweep or session, listed twice, outputs "
                            "that collide) before any task runs, and no store moves into place "
                            "before every task is done. The result equals the serial replay bit "
                            "for bit. --scheduler local starts a "
                            "cluster of --workers processes on this machine; an address uses a "
                            "running dask.distributed scheduler whose workers see the same files.")
    p.add_argument("folders", nargs="+", metavar="FOLDER",
                   help="sweep folders written by sac sweep and/or session folders")
    p.add_argument("--estimator", default="normalized",
                   choices=("normalized", "differential", "paper_eq"),
                   help="confocal estimator (docs/estimators.md)")
    p.add_argument("--trials", default=None,
                   help="A:B: use trials A to B-1 of every depth and session (default: all)")
    p.add_argument("--scheduler", default="local",
                   help="'local' or the address of a dask.distributed scheduler (tcp://HOST:PORT)")
    p.add_argument("--workers", type=integer(low=1, high=256), default=2,
                   help="worker processes of the local scheduler")
    p.add_argument("--min-confidence", type=number(low=0.0, high=1.0), default=0.3,
                   help="confidence (units of the on-plane response) below which a pixel has no depth")
    p.add_argument("--out", default=None,
                   help="the store to write, one folder only (default: FOLDER-ESTIMATOR[-trials-A-B].ome.zarr "
                        "beside each folder)")
    p.add_argument("--out-dir", default=None,
                   help="write every folder's FOLDER-ESTIMATOR[-trials-A-B].ome.zarr into this folder instead")
    add_quiet_argument(p)
    p.set_defaults(func=_reprocess)

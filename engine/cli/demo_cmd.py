"""``sac demo``: the whole loop on the simulated bench, with a report against ground truth."""

from __future__ import annotations

import json
from pathlib import Path

from engine.demo.run import RECIPES, run_demo


def _demo(args) -> int:
    calibration = None
    if args.calib:
        from engine.calib.io import load_calibration
        calibration = load_calibration(args.calib, rig_name=args.rig)
    report = run_demo(args.scene, rig=args.rig, out=Path(args.out), seed=args.seed,
                      calibration=calibration, trials=args.trials)
    print(json.dumps(report["figures"], indent=1, default=str)[:4000])
    print(f"wrote {args.out}/ (contact-sheet.png, report.json) in {report['seconds']} s")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="run the whole loop on the simulated bench")
    p.add_argument("--scene", default="soldier", choices=sorted(RECIPES))
    p.add_argument("--rig", default="demo")
    p.add_argument("--calib", default=None, help="a calibration file to use instead of the simulator's truth")
    p.add_argument("--trials", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/demo")
    p.set_defaults(func=_demo)

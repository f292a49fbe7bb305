"""``sac demo``: the whole loop on the simulated bench, with a report against ground truth."""

from __future__ import annotations

import json
from pathlib import Path

from engine.cli.numbers import integer
from engine.cli.pattern_options import add_grid_offsets_argument
from engine.storage.limits import MAX_TRIALS
from engine.cli.explain import add_command, add_format_argument, add_quiet_argument, record_outputs
from engine.cli.progress import ProgressLine
from engine.demo.run import RECIPES, run_demo


def _demo(args) -> int:
    from engine.storage.outputs import check_output_folder, output_folder

    check_output_folder(args.out)  # before minutes of work
    calibration = None
    if args.calib:
        from engine.calib.io import load_calibration
        calibration = load_calibration(args.calib, rig_name=args.rig)
    lines: dict = {}

    def progress(label: str, done: int, total: int) -> None:
        if label not in lines:
            lines[label] = ProgressLine(total, label=f"demo: acquire {label}", enabled=not args.quiet)
        lines[label].update(done, total=total)

    with output_folder(args.out):
        report = run_demo(args.scene, rig=args.rig, out=Path(args.out), seed=args.seed,
                          calibration=calibration, trials=args.trials, progress=progress,
                          grid_offsets=args.grid_offsets,
                          coaxial_probe={None: None, "central": True, "all": "all"}[args.coaxial],
                          out_format=args.format)
        record_outputs(args, args.out)
    print(json.dumps(report["figures"], indent=1, default=str)[:4000])
    print(f"wrote {args.out}/ (contact-sheet.png, report.json, made-by.json) in {report['seconds']} s")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "demo", summary="run the whole loop on the simulated bench",
                    example=["sac demo --scene soldier --out out/demo",
                             "sac demo --scene blocks --calib out/calib.json --out out/demo-measured"],
                    details="Acquire, reconstruct, make mattes and relight one scene; write the "
                            "images, a contact sheet and report.json measured against the "
                            "simulator's ground truth.")
    p.add_argument("--scene", default="soldier",
                   help=f"a still shipped scene (sac resources; recipes for {', '.join(sorted(RECIPES))}) "
                        "or a scene JSON file (the soldier's recipe unless its name is one of those)")
    p.add_argument("--rig", default="demo", help="a shipped rig name (sac rigs) or a rig JSON file")
    p.add_argument("--calib", default=None,
                   help="a calibration file to use instead of the simulator's truth")
    p.add_argument("--trials", type=integer(low=1, high=MAX_TRIALS), default=None,
                   help="number of pattern trials (default: the scene's recipe)")
    p.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="pattern and sensor noise seed")
    p.add_argument("--out", default="out/demo", help="output folder")
    add_grid_offsets_argument(p)
    p.add_argument("--coaxial", nargs="?", const="central", default=None, choices=("central", "all"),
                   help="coaxial probes before the trials: the central camera's share (plain "
                        "--coaxial) or every coaxial camera's share and blur (--coaxial all); "
                        "default: the scene's recipe")
    add_format_argument(p)
    add_quiet_argument(p)
    p.set_defaults(func=_demo)

"""``sac plan``: write the projector frames of a plan for acquisition with other software.

The folder holds ``manifest.json`` (kind "plan"), ``projector/<step>.png`` (show them in order)
and an empty ``frames/`` where the captured frames go as ``<step>.tiff`` (or PNG, or the
camera's RAW files); ``sac reconstruct PLAN`` then reads it. See docs/session-format.md.
"""

from __future__ import annotations

import sys

from engine.bench.calib_plan import DEFAULT_WAIT_S
from engine.cli.calibrate_cmd import DEPTHS_TYPE, calibration_stages
from engine.cli.numbers import number
from engine.storage.limits import MAX_SETTLE_S
from engine.errors import SacError

from engine.cli.explain import add_command, add_quiet_argument
from engine.cli.acquire_cmd import add_pattern_arguments, load_rig_and_calibration, plan_from_args


def _calibration_plan(args) -> int:
    from engine.bench.calib_plan import write_calibration_plan
    from engine.calib.procedure import layout_of_rig

    rig = args.rig or "demo"
    print("recording the calibration frames (a dry run on the design's simulated bench, about "
          "a minute)", file=sys.stderr)
    stage, finish = calibration_stages(args, layout_of_rig(rig), args.depths,
                                       radiometry=not args.no_radiometry, label="plan")
    manifest, _ = write_calibration_plan(args.out, rig, depths_mm=args.depths,
                                         board_square_mm=args.square_mm,
                                         radiometry=not args.no_radiometry,
                                         wait_after_frame_s=args.settle_s, progress=stage)
    finish()
    print(f"wrote {manifest['frames']} projector frames in {len(manifest['groups'])} groups to "
          f"{args.out}/projector, the board to print ({args.out}/board.svg) and a checklist "
          f"({args.out}/checklist.txt); before each group do what it says, save each capture "
          f"as {args.out}/frames/<same name>.tiff, then: sac calibrate --from {args.out} "
          f"--out calib.json", file=sys.stderr)
    for k, group in enumerate(manifest["groups"]):
        first, last = group["frames"][0]["name"], group["frames"][-1]["name"]
        factors = sorted({f["exposure_factor"] for f in group["frames"]})
        exposure = "" if factors == [1.0] else (
            f" Set the camera exposure per frame: {' / '.join(f'{v:g}' for v in factors)} x "
            f"{manifest['camera']['base_exposure_s']:g} s (manifest: exposure_factor).")
        print(f"group {k + 1}: frames {first}-{last}: {group['instruction']}{exposure}",
              file=sys.stderr)
    return 0


def _plan(args) -> int:
    from engine.sessions.plan_folder import write_plan_folder

    if args.calibration:
        return _calibration_plan(args)
    rig_doc, calibration = load_rig_and_calibration(args.rig, args.calib)
    plan, _, frame_for_step = plan_from_args(args, calibration)
    out = write_plan_folder(args.out, plan, calibration, frame_for_step, rig=rig_doc)
    print(f"wrote {len(plan)} projector frames to {out}/projector; save the captures as "
          f"{out}/frames/<same name>.tiff", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "plan", summary="write projector frames and a manifest for "
                                                "acquisition with other software",
                    example=["sac plan --rig demo --pattern sinuous --trials 32 --out out/plan",
                             "sac plan --calibration --rig demo --out out/calib-plan"],
                    details="Show projector/<step>.png in order, save each capture as "
                            "frames/<step>.tiff, then run sac reconstruct PLAN.")
    add_pattern_arguments(p, bench=False)  # plan has no --bench
    p.add_argument("--calibration", action="store_true",
                   help="write the calibration frames instead (then sac calibrate --from DIR); "
                        "the pattern options are not used")
    p.add_argument("--depths", type=DEPTHS_TYPE, default=[40.0, 80.0],
                   help="with --calibration: further screen/board depths in mm, comma-separated "
                        "(default: 40,80)")
    p.add_argument("--settle-s", type=number(low=0.0, high=MAX_SETTLE_S, unit="s"),
                   default=DEFAULT_WAIT_S,
                   help="with --calibration: the wait after the projector shows a frame before "
                        "the exposure, recorded in the plan for the capture software (default: "
                        f"{DEFAULT_WAIT_S:g})")
    add_quiet_argument(p)
    p.add_argument("--square-mm", type=number(positive=True, high=1000.0, unit="mm"), default=5.0,
                   help="with --calibration: the checker board's square size, mm")
    p.add_argument("--no-radiometry", action="store_true",
                   help="with --calibration: no exposure bracket and projector ramp")
    p.add_argument("--out", required=True, help="the plan folder")
    p.set_defaults(func=_plan)

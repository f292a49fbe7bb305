"""``sac plan``: write the projector frames of a plan for acquisition with other software.

The folder holds ``manifest.json`` (kind "plan"), ``projector/<step>.png`` (show them in order)
and an empty ``frames/`` where the captured frames go as ``<step>.tiff`` (or PNG, or the
camera's RAW files); ``sac reconstruct PLAN`` then reads it. See docs/session-format.md.
"""

from __future__ import annotations

import sys

from engine.cli.explain import add_command
from engine.cli.acquire_cmd import add_pattern_arguments, load_rig_and_calibration, plan_from_args


def _plan(args) -> int:
    from engine.sessions.plan_folder import write_plan_folder

    rig_doc, calibration = load_rig_and_calibration(args.rig, args.calib)
    plan, _, frame_for_step = plan_from_args(args, calibration)
    out = write_plan_folder(args.out, plan, calibration, frame_for_step, rig=rig_doc)
    print(f"wrote {len(plan)} projector frames to {out}/projector; save the captures as "
          f"{out}/frames/<same name>.tiff", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "plan", summary="write projector frames and a manifest for "
                                                "acquisition with other software",
                    example="sac plan --rig demo --pattern sinuous --trials 32 --out out/plan",
                    details="Show projector/<step>.png in order, save each capture as "
                            "frames/<step>.tiff, then run sac reconstruct PLAN.")
    add_pattern_arguments(p)
    p.add_argument("--out", required=True, help="the plan folder")
    p.set_defaults(func=_plan)

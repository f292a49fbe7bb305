"""``sac acquire``: drive a projector and a camera through a plan into a session folder.

On the simulated bench (the default devices) the calibration is the simulator's truth unless
``--calib`` is given; real devices (``--projector fullscreen:NAME --camera opencv:0`` ...) need
``--calib``. ``--resume`` continues an interrupted session from its first missing step, with
the plan, calibration and devices recorded in its manifest.
"""

from __future__ import annotations

import sys
from pathlib import Path

from engine.cli.pattern_options import add_grid_offsets_argument, add_tile_arguments, grid_offsets_option
from engine.cli.numbers import integer, number
from engine.storage.limits import MAX_LENGTH_MM, MAX_RETRIES, MAX_SETTLE_S, MAX_TIMEOUT_S, MAX_TRIALS, check_duration
from engine.cli.explain import add_command, add_quiet_argument
from engine.cli.progress import ProgressLine, sequencer_progress
from engine.cli.bench_args import add_bench_argument
from engine.errors import SacError
from engine.patterns import FAMILIES

SIM = "sim"


def add_pattern_arguments(p, *, bench: bool = True) -> None:
    """The rig, calibration and pattern options shared by ``sac acquire``, ``sweep`` and
    ``plan`` (``bench``: the command takes ``--bench``, whose rig is the default)."""
    p.add_argument("--rig", default=None,
                   help="a shipped rig name or a rig JSON file (default: demo"
                        f"{', or the bench' + chr(39) + 's' if bench else ''})")
    p.add_argument("--calib", default=None,
                   help="calibration JSON (default on the simulated bench: its true geometry)")
    p.add_argument("--pattern", default="sinuous", metavar="FAMILY",
                   help=f"pattern family: {', '.join(FAMILIES)} (see sac patterns)")
    p.add_argument("--trials", type=integer(low=1, high=MAX_TRIALS), default=32, help="number of pattern trials N")
    add_tile_arguments(p, tile_px=16, margin_px=2)
    add_grid_offsets_argument(p)
    p.add_argument("--depth-mm", type=number(low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM, unit="mm"), default=0.0,
                   help="focal plane of the patterns, mm in front of the reference plane")
    p.add_argument("--tilt", default="0,0", metavar="ROWS,COLS",
                   help="tilt of the focal plane in degrees: its depth grows down the rows / along "
                        "the columns by the tangent of these angles")
    p.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="pattern (and simulated noise) seed")
    p.add_argument("--dark", action="store_true", help="add a dark step before the trials")
    p.add_argument("--no-floodlit", action="store_true", help="omit the floodlit step")
    p.add_argument("--coaxial", nargs="?", const="central", default=None, choices=("central", "all"),
                   help="add coaxial probe steps (only one virtual projector lit: the measured "
                        "coaxial share): of the central camera's projector (plain --coaxial), or "
                        "one per virtual projector with a coaxial camera (--coaxial all), so "
                        "every coaxial camera uses its own share, each followed by the projector "
                        "lit with trial 0's pattern (the blur of its coaxial light)")


def add_device_options(p) -> None:
    """The capture options shared by ``sac acquire`` and ``sac sweep``."""
    p.add_argument("--settle-s", type=number(low=0.0, high=MAX_SETTLE_S, unit="s"), default=None,
                   help="wait after each frame is shown, s (a real projector's latency; "
                        "default: the bench's, 0)")
    p.add_argument("--timeout-s", type=number(positive=True, high=MAX_TIMEOUT_S, unit="s"),
                   default=None, help="capture time-out, s (default: the bench's, 5)")
    p.add_argument("--retries", type=integer(low=0, high=MAX_RETRIES), default=None,
                   help="failed captures allowed per step (default: the bench's, 3)")
    p.add_argument("--verify", default=None, choices=("auto", "frame-id", "brightness", "none"),
                   help="how each capture is checked to show the frame it should (default: the "
                        "bench's 'verify', auto)")


def load_rig_and_calibration(rig: str, calib: str | None):
    """(rig JSON snapshot, Calibration): from ``calib`` or else the simulator's truth."""
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig, load_rig_document

    rig = rig or "demo"
    spec = load_rig(rig)
    if calib:
        from engine.calib.io import load_calibration

        return load_rig_document(rig), load_calibration(calib, rig_name=spec.name)
    from engine.sim.truth import calibration_from_truth

    return load_rig_document(rig), calibration_from_truth(build_rig(spec))


def coaxial_steps(choice, calibration):
    """The plan's ``coaxial`` for ``--coaxial``: None/False none, "central" (or True, as older
    sweeps recorded it) the central camera's probe, "all" one probe per coaxial projector."""
    if choice == "all":
        from engine.pipeline.frames import probe_projectors

        projectors = probe_projectors(calibration)
        if not projectors:
            raise SacError("--coaxial all: no camera of the calibration is coaxial with a projector")
        return projectors
    return choice in ("central", True)


def plan_from_args(args, calibration, *, focal_plane=None):
    """(Plan, PatternSequence, frame_for_step) for the pattern options on ``calibration``, on
    ``focal_plane`` (a ``FocalPlane``; default: the one of --depth-mm and --tilt)."""
    from engine.base.plan import Plan
    from engine.geometry.plane_induced import focal_plane_option
    from engine.patterns import generate

    patterns = generate(args.pattern, shape_rc=calibration.ref_shape_rc, trials=args.trials,
                        tile_px=args.tile_px, margin_px=args.margin_px, fill=args.fill,
                        seed=args.seed, **grid_offsets_option(args))
    if focal_plane is None:
        focal_plane = focal_plane_option(args.depth_mm, getattr(args, "tilt", None))
    plan = Plan.for_patterns(patterns, focal_plane=focal_plane, dark=args.dark,
                             floodlit=not args.no_floodlit,
                             coaxial=coaxial_steps(args.coaxial, calibration),
                             coaxial_blur=getattr(args, "coaxial", None) == "all",
                             id_bits=int(calibration.frame_id.get("bits", 10)))
    return plan, patterns, frames_for_plan(plan, calibration, patterns)


def frames_for_plan(plan, calibration, patterns=None):
    """``frame_for_step`` of a plan (``engine.pipeline.run.build_run``): its patterns (rebuilt
    from the recorded parameters for --resume) composed for its focal plane."""
    from engine.pipeline.run import build_run

    return build_run(plan, calibration, patterns=patterns, listen=False).frames


def devices_record(spec) -> dict:
    """What a manifest records of a run's devices: the whole bench, its paths absolute."""
    return {"bench": spec.absolute().to_dict()}


def open_devices(devices: dict, calibration):
    """(projector, camera) for a devices record: {"bench": bench document}, or the older
    {"projector", "camera", "rig", "scene", "seed"}."""
    if "bench" in devices:
        from engine.bench.devices import BenchFormats, bench_devices
        from engine.bench.schema import bench_from_dict

        spec = bench_from_dict(devices["bench"], base=Path("/"), where="the recorded bench")
        return bench_devices(spec, BenchFormats(calibration.projector_format,
                                                calibration.camera_format,
                                                dict(calibration.frame_id)))
    if devices["projector"] == SIM or devices["camera"] == SIM:
        if devices["projector"] != devices["camera"]:
            raise SacError("the simulated bench provides both devices: give neither --projector "
                           "nor --camera, or both")
        from engine.devices.simulated import SimulatedBench

        bench = SimulatedBench(devices["rig"], devices["scene"], seed=int(devices["seed"]))
        return bench.projector, bench.camera
    from engine.devices.spec import camera_from_spec, projector_from_spec

    return (projector_from_spec(devices["projector"], frame_format=calibration.projector_format),
            camera_from_spec(devices["camera"], frame_format=calibration.camera_format))


def progress_printer(label: str = "acquire"):
    """An ``on_progress`` callback of the sequencer: counts, rate and ETA on stderr."""
    return sequencer_progress(ProgressLine(0, label=label))


def _acquire(args) -> int:
    from engine.acquisition.run import run_to_end
    from engine.acquisition.sequencer import AcquisitionOptions
    from engine.sessions.writer import SessionWriter

    out = Path(args.out)
    if args.resume:
        writer = SessionWriter.resume(out)
        recorded = writer.manifest.get("acquisition", {})
        devices = dict(recorded.get("devices", {}))
        if not devices:
            raise SacError(f"session {str(out)!r} does not record its devices; it cannot be "
                           "resumed by sac acquire")
        options = AcquisitionOptions(**recorded.get("options", {}))
        calibration, plan = writer.calibration, writer.plan
        frame_for_step = frames_for_plan(plan, calibration)
        kept = f" ({writer.kept_count} intact later steps kept)" if writer.kept_count else ""
        print(f"resuming {out} at step {writer.next_index} of {len(plan)}{kept}", file=sys.stderr)
    else:
        from engine.bench.devices import acquisition_options
        from engine.cli.bench_args import bench_of_args, rig_and_calibration

        bench = bench_of_args(args)
        options = acquisition_options(bench, settle_s=args.settle_s,
                                      capture_timeout_s=args.timeout_s,
                                      max_retries=args.retries, verify=args.verify)
        devices = devices_record(bench)
        rig_doc, calibration = rig_and_calibration(bench, args.calib)
        plan, _, frame_for_step = plan_from_args(args, calibration)
        check_duration(options.settle_s * len(plan),
                       what=f"{len(plan)} steps with --settle-s {options.settle_s:g}")
        # The devices (an unknown scene, a bad spec) before the folder: a refusal leaves nothing.
        projector, camera = open_devices(devices, calibration)
        writer = SessionWriter.create(out, plan, calibration, rig=rig_doc,
                                      acquisition={"options": options.to_dict(),
                                                   "devices": devices})
    if writer.complete:
        writer.close()
        print(f"{out} is already complete ({len(plan)} steps)", file=sys.stderr)
        return 0
    if args.resume:
        try:
            projector, camera = open_devices(devices, calibration)
        except BaseException:
            writer.close()
            raise
    # a fresh session that stops before its first frame (a projector refused on open, no
    # display, Ctrl-C) is removed: no folder left behind, and the advice says so
    outcome = run_to_end(writer, projector=projector, camera=camera,
                         frame_for_step=frame_for_step, options=options,
                         on_progress=None if args.quiet else progress_printer(),
                         resume_command=f"sac acquire --resume --out {out}",
                         discard_if_empty=not args.resume)
    print(f"wrote {outcome.written} steps to {out}", file=sys.stderr)
    from engine.acquisition.timing import session_timing

    print(session_timing(out), file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "acquire", summary="acquire a session (simulated bench or real devices)",
                    example=["sac acquire --rig demo --scene soldier --trials 32 --out out/session",
                             "sac acquire --out out/session --resume"],
                    details="Every frame is on disk as it arrives; --resume continues an "
                            "interrupted session.")
    add_pattern_arguments(p)
    p.add_argument("--scene", default="soldier", help="scene of the simulated bench")
    p.add_argument("--projector", default=None,
                   help="projector spec (null, fullscreen:SCREEN); default: the simulated bench")
    p.add_argument("--camera", default=None,
                   help="camera spec (opencv:SOURCE, folder:PATH, pylon:SERIAL); default: the simulated bench")
    add_bench_argument(p)
    add_device_options(p)
    p.add_argument("--out", required=True, help="the session folder")
    p.add_argument("--resume", action="store_true", help="continue an interrupted session")
    add_quiet_argument(p)
    p.set_defaults(func=_acquire)

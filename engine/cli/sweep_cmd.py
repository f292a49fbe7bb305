"""``sac sweep``: a focal sweep, one confocal session per depth, into a stack and a depth map.

``sac sweep --rig demo --scene relief --depths=-20:20:2 --pattern pseudo-random --trials 16
--tile-px 16 --margin-px 2 --out SWEEP`` acquires, for each depth, a session with the patterns
refocused there (under ``SWEEP/depth_<k>_<depth>mm/``, written frame by frame by the same
sequencer and session writer as ``sac acquire``), reconstructs each, and writes ``stack.tif``,
``stack-sap.tif``, ``depth-map.tif`` + ``.png``, ``confidence.tif`` and ``sweep.json`` (see
``docs/sweep.md``). ``--resume --out SWEEP`` continues an interrupted sweep with the recorded
parameters. Write a negative first depth as ``--depths=-20:20:2`` (argparse would read
``-20:20:2`` as an option).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from engine.cli.numbers import number
from engine.cli.acquire_cmd import (add_device_options, add_pattern_arguments,
                                    devices_record, open_devices, plan_from_args)
from engine.cli.bench_args import add_bench_argument
from engine.cli.progress import ProgressLine
from engine.cli.explain import add_command, add_quiet_argument, record_outputs
from engine.errors import SacError
from engine.storage.limits import check_duration
from engine.storage.lock import FolderLock
from engine.storage.outputs import check_output_folder, only_lock_inside, output_folder
from engine.geometry.plane_induced import focal_plane_option

# The options a sweep records in sweep.json and takes back on --resume.
RECORDED = ("rig", "calib", "scene", "projector", "camera", "depths", "pattern", "trials",
            "tile_px", "margin_px", "fill", "seed", "dark", "coaxial", "settle_s", "timeout_s",
            "retries", "verify", "min_confidence")
OPTIONAL = ("bench", "tilt", "grid_offsets")  # recorded by newer sweeps only


def _recorded_args(out: Path) -> argparse.Namespace:
    from engine.sweep.reconstruct import read_sweep_json

    params = read_sweep_json(out).get("parameters")
    if not isinstance(params, dict) or set(RECORDED) - set(params):
        raise SacError(f"{out / 'sweep.json'}: 'parameters' must record {', '.join(RECORDED)}")
    return argparse.Namespace(**{k: params[k] for k in RECORDED},
                              **{k: params.get(k) for k in OPTIONAL}, depth_mm=None,
                              no_floodlit=False, out=str(out), resume=True,
                              quiet=False)


def _sweep(args) -> int:
    from engine.acquisition.sequencer import AcquisitionOptions
    from engine.sweep.acquire import acquire_sweep
    from engine.sweep.depths import parse_depths
    from engine.sweep.reconstruct import reconstruct_sweep, write_sweep_json, SWEEP_SCHEMA, SWEEP_VERSION

    out = Path(args.out)
    quiet = args.quiet
    if args.resume:
        args = _recorded_args(out)
    else:
        if args.depths is None:
            raise SacError("--depths A:B:STEP is required (mm, e.g. --depths=-20:20:2)")
        if args.depth_mm is not None:
            raise SacError("sac sweep takes --depths A:B:STEP, not --depth-mm")
        if args.no_floodlit:
            raise SacError("sac sweep needs the floodlit step (cross-sections are C / F)")
        check_output_folder(out, what="sweep folder")
        if out.exists() and not only_lock_inside(out):
            raise SacError(f"sweep folder {str(out)!r} already exists and is not empty "
                           "(--resume it, or choose another --out)")
        if args.calib:
            args.calib = str(Path(args.calib).resolve())
        if args.bench and Path(args.bench).exists():  # a file: recorded absolute; a
            args.bench = str(Path(args.bench).resolve())  # shipped name stays a name
    parse_depths(args.depths)  # the syntax, before anything is loaded
    from engine.bench.devices import acquisition_options
    from engine.cli.bench_args import bench_of_args, rig_and_calibration

    bench = bench_of_args(args)
    devices = devices_record(bench)
    options = acquisition_options(bench, settle_s=args.settle_s, capture_timeout_s=args.timeout_s,
                                  max_retries=args.retries, verify=args.verify)
    if not 0 <= args.min_confidence < 1:
        raise SacError(f"--min-confidence must be in [0, 1), got {args.min_confidence}")
    rig_doc, calibration = rig_and_calibration(bench, args.calib)
    depths = parse_depths(args.depths, focal_distance_mm=calibration.focal_distance_mm)

    tilted = focal_plane_option(0.0, args.tilt)   # every depth's plane: this tilt at that depth

    def plan_for_depth(depth_mm: float):
        plan, _, frame_for_step = plan_from_args(argparse.Namespace(**{**vars(args),
                                                                       "no_floodlit": False}),
                                                 calibration, focal_plane=tilted.at_depth(depth_mm))
        return plan, frame_for_step

    # bad pattern options fail before the folder is made
    steps_per_depth = len(plan_for_depth(float(depths[0]))[0])
    check_duration(options.settle_s * steps_per_depth * len(depths),
                   what=f"{len(depths)} depths of {steps_per_depth} steps with settle "
                        f"{options.settle_s:g} s")
    for depth in depths:  # and a plane (depth and tilt) the rig cannot focus
        calibration.at_plane(tilted.at_depth(float(depth)))
    parameters = {k: getattr(args, k, None) for k in RECORDED + OPTIONAL}
    from engine.sweep.sizes import plan_disk

    # the bytes it will write, said and checked before any device or folder is touched
    planned = plan_disk(out, calibration, depths=len(depths), steps_per_depth=steps_per_depth)
    if not quiet:
        print(planned, file=sys.stderr)
    projector, camera = open_devices(devices, calibration)  # a bad device before the folder
    if not args.resume:
        with output_folder(out, what="sweep folder"):  # removed again if this fails
            write_sweep_json(out, {"schema": SWEEP_SCHEMA, "schema_version": SWEEP_VERSION,
                                   "state": "acquiring", "depths_mm": depths.tolist(),
                                   "parameters": parameters})
    lock = FolderLock(out, what="sweep").acquire()  # one sweep writer at a time, --resume included
    try:
        # One line for the whole sweep: every frame is captured, then read back by the
        # reconstruction, so the ETA counts both (on the demo bench a read-back frame took
        # 0.1 s against 0.08 s captured: one rate serves both halves).
        frames = len(depths) * steps_per_depth
        line = ProgressLine(2 * frames, label="sweep", unit="frames", enabled=not quiet)
        at = {"index": 0, "depth_mm": float(depths[0])}

        def on_depth(index, depth_mm, folder, next_step):
            at.update(index=index, depth_mm=depth_mm)
            if next_step:
                line.say(f"depth {index + 1}/{len(depths)} ({depth_mm:g} mm): resuming "
                         f"{folder.name} at step {next_step}")

        def on_progress(p):  # the line's ETA is the sweep's (frames captured and read back)
            line.update(at["index"] * steps_per_depth + p.done,
                        note=f"depth {at['index'] + 1}/{len(depths)} ({at['depth_mm']:g} mm) "
                             f"{p.done}/{p.total}")

        folders = acquire_sweep(out, depths, calibration=calibration, plan_for_depth=plan_for_depth,
                                projector=projector, camera=camera, rig_doc=rig_doc, devices=devices,
                                options=options, on_depth=on_depth, on_progress=on_progress)
        read_back = {"depth": 0}

        def on_read(step, frame):
            line.advance(note=f"reconstruct depth {read_back['depth'] + 1}/{len(depths)}")

        def on_rebuilt(done, total):
            read_back["depth"] = done

        line.update(frames, note="reconstruct")
        report = reconstruct_sweep(out, folders, depths, calibration=calibration,
                                   parameters=parameters, min_confidence=args.min_confidence,
                                   progress=on_rebuilt, on_step=on_read)
        record_outputs(args, out)
        band = report["band"]
        print(f"wrote {len(depths)} cross-sections to {out / 'stack.tif'}; band FWHM "
              f"{_mm(band['measured_fwhm_mm'])} measured, {_mm(band['predicted_fwhm_mm'])} predicted; "
              f"{100 * report['depth_map']['confident_fraction']:.0f}% of pixels have a depth",
              file=sys.stderr)
        return 0
    finally:
        lock.release()


def _mm(value) -> str:
    return "n/a" if value is None or value != value else f"{value:.1f} mm"


def register(subparsers) -> None:
    p = add_command(subparsers, "sweep", summary="focal sweep: confocal cross-sections at many "
                                                 "depths, a depth map and the band width",
                    example=["sac sweep --rig demo --scene relief --depths=-30:42:3 --trials 12 "
                             "--out out/sweep",
                             "sac sweep --out out/sweep --resume"],
                    details="Write a negative first depth as --depths=-30:42:3 (argparse reads "
                            "-30:42:3 as an option). Says the bytes it will write before it "
                            "starts and refuses a disk that cannot hold them.")
    add_pattern_arguments(p)
    for action in p._actions:  # the sweep's depths come from --depths; keep --depth-mm out of sight
        if action.dest == "depth_mm":
            action.default, action.help = None, argparse.SUPPRESS
        if action.dest == "no_floodlit":  # cross-sections are C / F: refused if given
            action.help = argparse.SUPPRESS
    p.set_defaults(pattern="pseudo-random")
    p.add_argument("--depths", default=None,
                   help="A:B:STEP focal depths in mm in front of the reference plane "
                        "(write --depths=-20:20:2 when A is negative)")
    p.add_argument("--scene", default="relief", help="scene of the simulated bench")
    p.add_argument("--projector", default=None, help="projector spec; default: the simulated bench")
    p.add_argument("--camera", default=None, help="camera spec; default: the simulated bench")
    add_bench_argument(p)
    add_device_options(p)
    p.add_argument("--min-confidence", type=number(low=0.0, high=1000.0), default=0.3,
                   help="confidence (in units of the on-plane response) below which a pixel "
                        "has no depth")
    p.add_argument("--out", required=True, help="the sweep folder")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    add_quiet_argument(p)
    p.set_defaults(func=_sweep)

"""``sac live``: confocal video on the simulated bench, patterns projected continuously.

Trial t shows pattern ``t mod N`` of the plan; the confocal + SAP image of the last
``--window`` trials is made every ``--every`` trials and written as a video frame
(``video/frame_NNNNNN.png``, NNNNNN the trial of the window's last frame as in ``live.json``,
and ``video.avi``, readable after every frame). Everything is checked before the first trial
(aims, the ring, memory); a run stopped by an error, Ctrl-C or a kill keeps its frames and
``sac live --resume --out DIR`` finishes it (``engine.live.record``). ``--aim DEPTH@TRIAL`` re-aims the patterns at
another plane from that trial on (the depth slider of the GUI). The last ``--ring`` camera
frames stay in memory and are written only with ``--save-ring``. ``live.json`` reports the
processing rate (the simulator's rendering excluded: it is far slower than a real bench) and,
on moving scenes, each video frame's correlation with the unoccluded target where it is then.
"""

from __future__ import annotations

import time
from pathlib import Path

from engine.cli.explain import add_command, add_quiet_argument, record_outputs
from engine.cli.pattern_options import add_tile_arguments
from engine.cli.numbers import integer, number
from engine.base.ports import DeviceError
from engine.errors import SacError
from engine.patterns import FAMILIES
from engine.storage.limits import MAX_LENGTH_MM

ESTIMATORS = ("differential", "normalized")


def _aims(values, *, frames: int) -> dict[int, float]:
    aims = {}
    for text in values or []:
        depth, sep, trial = text.partition("@")
        try:
            aims[int(trial)] = float(depth)
        except ValueError:
            raise SacError(f"--aim {text!r}: expected DEPTH_MM@TRIAL, e.g. 12@64") from None
        if not sep or int(trial) < 0 or not abs(float(depth)) <= MAX_LENGTH_MM:
            raise SacError(f"--aim {text!r}: expected DEPTH_MM@TRIAL with TRIAL >= 0 and a "
                           f"finite depth within +-{MAX_LENGTH_MM:g} mm")
        if int(trial) >= frames:
            raise SacError(f"--aim {text!r}: trial {int(trial)} is never reached (--frames "
                           f"{frames} runs trials 0-{frames - 1})")
    return aims


def _check_save_ring(args) -> None:
    """--save-ring needs a ring, and a folder it can fill: checked before the run, not after."""
    if args.save_ring is None:
        return
    if not args.ring:
        raise SacError("--save-ring writes the ring's frames: give --ring N (frames kept) too")
    from engine.storage.outputs import check_output_folder, only_lock_inside

    ring_out = check_output_folder(args.save_ring, what="--save-ring folder")
    if ring_out.exists() and not only_lock_inside(ring_out):
        raise SacError(f"--save-ring folder {str(ring_out)!r} already exists and is not empty; "
                       "choose another")
    if Path(args.save_ring).absolute() == Path(args.out).absolute():
        raise SacError("--save-ring must be another folder than --out")


def _live(args) -> int:
    from engine.live.record import LiveRecord

    if args.resume:
        record = LiveRecord.resume(Path(args.out))
        try:
            recorded = _recorded_args(record.report["argv"], args)
        except BaseException:
            record.close()
            raise
        return _start(recorded, record)
    preflight(args)
    record = LiveRecord.create(Path(args.out), argv=_words(args), fps=_video_fps(args))
    return _start(args, record)


def preflight(args) -> dict[int, float]:
    """Every check of the options that needs no bench, before anything is built or written
    (``--aim`` failed at its trial, ``--save-ring`` after the run); returns the aims."""
    from engine.live.schedule import check_window

    aims = _aims(args.aim, frames=args.frames)
    check_window(args.window, args.trials)
    if args.frames < args.window:
        raise SacError(f"--frames {args.frames} is less than --window {args.window}: the first "
                       "video frame comes once the window is full")
    _check_save_ring(args)
    return aims


def _words(args) -> list[str]:
    """The command line's words after ``sac live`` (recorded for --resume)."""
    import shlex

    return shlex.split(getattr(args, "command_line", "sac live"))[2:]


def _recorded_args(argv: list[str], given):
    """The options of the run being resumed, re-parsed (and so re-checked) from its words."""
    from engine.cli.main import build_parser

    import contextlib
    import io

    with contextlib.redirect_stderr(io.StringIO()):
        try:
            args = build_parser().parse_args(["live", *argv])
        except SystemExit:
            raise SacError(f"live report of {given.out}: its recorded options do not parse "
                           f"({' '.join(argv)[:200]})") from None
    if Path(args.out).absolute() != Path(given.out).absolute():
        args.out = given.out  # the folder was moved: it is the one given now
    args.resume, args.quiet = True, given.quiet
    args.command_line = getattr(given, "command_line", "sac live --resume")
    return args


def _video_fps(args) -> float:
    """Playback rate: ``--video-fps``, or the trials' own rate capped at 10 frames a second so
    that a short run plays long enough to follow (17 frames at 25 fps were 0.68 s)."""
    return args.video_fps or min(10.0, max(1.0, args.rate_hz / args.every))


def _start(args, record) -> int:
    """Open the bench and run; a failure before the first frame removes the folder, a later
    one keeps the frames and says how to continue (built from what is on disk)."""
    devices = None
    try:
        aims = preflight(args) if args.resume else _aims(args.aim, frames=args.frames)
        _check_plan(args, aims)  # before the bench (seconds to build) or a device is opened
        if args.projector or args.camera:
            source, cal, devices = _open_devices(args)
        else:
            from engine.live.simulated import SimulatedLiveSource

            source = SimulatedLiveSource(args.rig, args.scene, seed=args.seed)
            cal = source.calibration
        result = _run(args, source, cal, aims, record)
    except KeyboardInterrupt as exc:
        reason = exc.args[0] if exc.args else "interrupted"
        raise KeyboardInterrupt(f"{reason}; {record.stop()}") from None
    except (SacError, DeviceError) as exc:  # a camera that delivers nothing: CaptureTimeout
        raise SacError(f"{exc}; {record.stop()}") from None
    except BaseException:
        record.stop()
        raise
    finally:
        record.close()
        for device in devices or ():
            device.close()
    return result


def _check_plan(args, aims) -> None:
    """The checks that need the rig's calibration but no bench: every plane the run will aim
    at (``--aim 5000@20`` failed at trial 20) and the memory of the plan, the window and the
    ring (``engine.live.memory``), from the measured calibration or the design's truth."""
    from engine.live.memory import check_live_memory

    if args.calib:
        from engine.cli.acquire_cmd import load_rig_and_calibration

        cal = load_rig_and_calibration(args.rig, args.calib)[1]
    else:
        from engine.rigs.build import build_rig
        from engine.rigs.schema import load_rig
        from engine.sim.truth import calibration_from_truth

        cal = calibration_from_truth(build_rig(load_rig(args.rig)))
    check_live_memory(cal, patterns=args.trials, window=args.window, ring=args.ring,
                      bin_factor=args.bin, sums=args.sums)
    for depth in {args.depth_mm, *aims.values()}:
        cal.at_depth(float(depth))


def _open_devices(args):
    """(capture, calibration, devices) for --projector/--camera (real devices)."""
    from engine.cli.acquire_cmd import SIM, load_rig_and_calibration, open_devices
    from engine.live.session import port_capture

    if not args.calib:
        raise SacError("real devices need --calib (a measured calibration of the rig)")
    if not (args.projector and args.camera) or SIM in (args.projector, args.camera):
        raise SacError("give both --projector and --camera for real devices (neither: the "
                       "simulated bench)")
    _, cal = load_rig_and_calibration(args.rig, args.calib)
    projector, camera = open_devices({"projector": args.projector, "camera": args.camera,
                                      "rig": args.rig, "scene": args.scene, "seed": args.seed}, cal)
    projector.open()
    camera.open()
    return port_capture(projector, camera, cal.camera_format), cal, (projector, camera)


def _start_trial(args, record, aims) -> tuple[int, float]:
    """(first trial to run, its focal depth): 0 for a new run; on --resume the window before
    the first missing video frame is run again (no aim can fall inside it: the last frame
    written had a full window on one plane)."""
    first = 0 if record.last_trial is None else max(0, record.last_trial + 1 - args.window)
    depth = args.depth_mm
    for trial in sorted(aims):
        if trial <= first:
            depth = aims[trial]
    return first, depth


def _run(args, source, cal, aims, record) -> int:
    import numpy as np

    from engine.cli.progress import ProgressLine
    from engine.demo.figures import ncc
    from engine.imageio import to_display_u8
    from engine.geometry.plane_induced import FocalPlane
    from engine.live.record import frame_name
    from engine.live.session import LiveSession
    from engine.patterns.sequence import generate
    from engine.pipeline.products import filled

    renderer = getattr(source, "renderer", None)   # the simulated bench knows the truth
    patterns = generate(args.pattern, shape_rc=cal.ref_shape_rc, trials=args.trials,
                        tile_px=args.tile_px, margin_px=args.margin_px, fill=args.fill, seed=args.seed)
    first, depth = _start_trial(args, record, aims)
    session = LiveSession(cal, patterns, source, window=args.window,
                          focal_plane=FocalPlane(depth),
                          rate_hz=args.rate_hz, bin_factor=args.bin, ring=args.ring,
                          estimator=args.estimator, dlp=args.dlp, sums=args.sums)
    session.trial = first
    progress = ProgressLine(args.frames, label="sac live", unit="trials", enabled=not args.quiet)
    if first:
        progress.say(f"resuming after trial {record.last_trial} ({record.frames} video frames "
                     f"kept): the window's {record.last_trial + 1 - first} trials run again first")
    else:
        progress.say(f"filling the window ({args.window} trials) before the first video frame")
    white = record.report["white"]
    image_s = 0.0
    while session.trial < args.frames:
        if session.trial in aims and session.trial > first:
            session.aim(session.focal_plane.at_depth(aims[session.trial]))
            progress.say(f"trial {session.trial}: re-aimed at {session.focal_plane.describe()}; "
                         "the window restarts")
        session.step()
        progress.update(session.trial)
        trial = session.trial - 1   # the window's last trial: the frame's name and entry
        if (not session.window_full or (session.trial - session.window) % args.every
                or (record.last_trial is not None and trial <= record.last_trial)):
            continue
        start = time.perf_counter()
        images = session.images(sap=False)   # the video shows confocal + SAP
        video = images.confocal if args.show == "confocal" else images.confocal_sap
        picture = filled(video)
        image_s += time.perf_counter() - start
        white = float(np.percentile(picture, 99.5)) if white is None else white
        white = white if white > 0 else 1.0
        u8 = to_display_u8(np.clip(picture, 0, None), white=white)
        entry = {"trial": trial, "depth_mm": session.focal_plane.depth_mm,
                 "file": frame_name(trial)}
        truth = None if renderer is None else renderer.truth_at(trial / session.rate_hz,
                                                          depth_mm=session.focal_plane.depth_mm)
        if truth is not None and truth.target_image.any():   # the target where it is now
            entry["ncc_with_target_now"] = ncc(video.image, truth.target_image, video.valid)
        record.add_frame(u8, entry, white=white)
    progress.close()
    ran = max(1, session.trial - first)
    summary = {"rig": args.rig, "scene": args.scene,
               "ref_px_mm": session.calibration.ref_px_mm,  # the video's pixel (napari reader)
               "moving": renderer is not None and renderer.moving, "trials": session.trial,
               "window": session.window, "pattern": patterns.params, "rate_hz": args.rate_hz,
               "dlp": session.dlp, "devices": {"projector": args.projector or "sim",
                                               "camera": args.camera or "sim"},
               "benches_built": None if renderer is None else renderer.renderers_built,
               "update_ms_per_trial": 1e3 * session.update_s / ran,
               "image_ms": 1e3 * image_s / max(1, record.frames)}
    record.finish(summary)
    record_outputs(args, record.out)
    if args.save_ring:
        session.save_ring(Path(args.save_ring))
    if not args.quiet:
        print(f"sac live: {session.trial} trials, {record.frames} video frames "
              f"({record.frames / record.report['video_fps']:.1f} s at "
              f"{record.report['video_fps']:g} fps) in {record.out}; update "
              f"{summary['update_ms_per_trial']:.2f} ms/trial, image {summary['image_ms']:.1f} ms "
              f"(rendering excluded)")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "live", summary="confocal video: patterns projected continuously, "
                    "the image of the last trials shown as they arrive",
                    example=["sac live --scene soldier-walking --window 32 --frames 96 --out out/live",
                             "sac live --scene soldier --aim 12@64 --frames 128 --save-ring out/ring "
                             "--ring 32 --out out/live2"])
    p.add_argument("--rig", default="demo", help="a shipped rig name or a rig JSON file")
    p.add_argument("--projector", default=None,
                   help="projector spec for real devices (docs/devices.md), with --camera and --calib")
    p.add_argument("--camera", default=None, help="camera spec for real devices (docs/devices.md)")
    p.add_argument("--calib", default=None, help="calibration JSON of the rig (real devices)")
    p.add_argument("--scene", default="soldier-walking", help="a shipped scene (moving or not)")
    p.add_argument("--pattern", default="permuted", metavar="FAMILY",
                   help=f"pattern family: {', '.join(FAMILIES)}")
    p.add_argument("--trials", type=integer(low=1, high=4096), default=16,
                   help="patterns in the plan, N (the schedule cycles through them)")
    add_tile_arguments(p, tile_px=16, margin_px=2)
    p.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="pattern and noise seed")
    p.add_argument("--window", type=integer(low=1, high=65536), default=32,
                   help="trials in the sliding window (a multiple of --trials)")
    p.add_argument("--depth-mm", type=number(low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM, unit="mm"),
                   default=0.0, help="focal plane, mm in front of the reference plane")
    p.add_argument("--aim", action="append", metavar="DEPTH@TRIAL",
                   help="re-aim at DEPTH mm from trial TRIAL on (repeatable), e.g. 12@64")
    p.add_argument("--frames", type=integer(low=1, high=10**7), default=96, help="trials to run")
    p.add_argument("--every", type=integer(low=1, high=10**6), default=4,
                   help="trials between two video frames")
    p.add_argument("--rate-hz", type=number(positive=True, high=1e6), default=100.0,
                   help="trial rate of the simulated camera, Hz (the trials' time stamps)")
    p.add_argument("--bin", type=integer(low=1, high=2), default=1,
                   help="camera-space binning, 1 or 2 (2: a quarter of the work, half the resolution)")
    p.add_argument("--sums", default="pattern", choices=("pattern", "class"),
                   help="keep frames summed per pattern (one pass a trial, 3N per image) or the "
                        "estimator sums (three passes a trial, none per image)")
    p.add_argument("--estimator", default="differential", choices=ESTIMATORS,
                   help="confocal estimator (the floodlit is synthesised from the window)")
    p.add_argument("--show", default="confocal-sap", choices=("confocal-sap", "confocal"),
                   help="the video: every camera's confocal image combined, or the reference "
                        "camera's confocal image")
    p.add_argument("--dlp", default=None, choices=("dlpc350", "dlpc900", "rgb"),
                   help="record the DLP bit-plane each trial would be played as (order)")
    p.add_argument("--ring", type=integer(low=0, high=100000), default=0,
                   help="camera frames kept in memory (0: none)")
    p.add_argument("--save-ring", default=None, metavar="DIR",
                   help="write the ring's frames and live.json to DIR at the end")
    p.add_argument("--video-fps", type=number(positive=True, high=1000.0), default=None,
                   help="playback rate of video.avi (default: the trials' rate over --every, at "
                        "most 10, so a short run plays long enough to follow)")
    p.add_argument("--out", required=True, help="output folder (video frames, video.avi, live.json)")
    p.add_argument("--resume", action="store_true",
                   help="finish a stopped run in --out with its recorded options")
    add_quiet_argument(p)
    p.set_defaults(func=_live)

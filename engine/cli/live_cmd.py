"""``sac live``: confocal video on the simulated bench, patterns projected continuously.

Trial t shows pattern ``t mod N`` of the plan; the confocal + SAP image of the last
``--window`` trials is made every ``--every`` trials and written as a video frame
(``video/frame_NNNNNN.png`` and ``video.avi``). ``--aim DEPTH@TRIAL`` re-aims the patterns at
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
from engine.errors import SacError
from engine.patterns import FAMILIES
from engine.storage.limits import MAX_LENGTH_MM

ESTIMATORS = ("differential", "normalized")


def _aims(values) -> dict[int, float]:
    aims = {}
    for text in values or []:
        depth, sep, trial = text.partition("@")
        try:
            aims[int(trial)] = float(depth)
        except ValueError:
            raise SacError(f"--aim {text!r}: expected DEPTH_MM@TRIAL, e.g. 12@64") from None
        if not sep or int(trial) < 0 or abs(float(depth)) > MAX_LENGTH_MM:
            raise SacError(f"--aim {text!r}: expected DEPTH_MM@TRIAL with TRIAL >= 0")
    return aims


def _live(args) -> int:
    from engine.live.schedule import check_window
    from engine.live.simulated import SimulatedLiveSource

    aims = _aims(args.aim)
    check_window(args.window, args.trials)   # before the bench is built
    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SacError(f"output folder {str(out)!r} already exists and is not empty")
    devices = None
    if args.projector or args.camera:
        source, cal, devices = _open_devices(args)
    else:
        source = SimulatedLiveSource(args.rig, args.scene, seed=args.seed)
        cal = source.calibration
    try:
        return _run(args, source, cal, aims, out)
    finally:
        for device in devices or ():
            device.close()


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


def _run(args, source, cal, aims, out) -> int:
    import cv2
    import numpy as np

    from engine.cli.progress import ProgressLine
    from engine.demo.figures import ncc
    from engine.imageio import to_display_u8, write_png
    from engine.geometry.plane_induced import FocalPlane
    from engine.live.session import LiveSession
    from engine.patterns.sequence import generate
    from engine.pipeline.products import filled
    from engine.storage.atomic import write_json

    bench = getattr(source, "bench", None)   # the simulated bench knows the truth
    patterns = generate(args.pattern, shape_rc=cal.ref_shape_rc, trials=args.trials,
                        tile_px=args.tile_px, margin_px=args.margin_px, fill=args.fill, seed=args.seed)
    session = LiveSession(cal, patterns, source, window=args.window,
                          focal_plane=FocalPlane(args.depth_mm),
                          rate_hz=args.rate_hz, bin_factor=args.bin, ring=args.ring,
                          estimator=args.estimator, dlp=args.dlp, sums=args.sums)
    (out / "video").mkdir(parents=True, exist_ok=True)
    progress = ProgressLine(args.frames, label="sac live", unit="trials", enabled=not args.quiet)
    writer, shown, white = None, [], None
    image_s = 0.0
    for _ in range(args.frames):
        if session.trial in aims:
            session.aim(session.focal_plane.at_depth(aims[session.trial]))
            progress.say(f"trial {session.trial}: re-aimed at {session.focal_plane.describe()}; "
                         "the window restarts")
        session.step()
        progress.advance()
        if not session.window_full or (session.trial - session.window) % args.every:
            continue
        start = time.perf_counter()
        images = session.images(sap=False)   # the video shows confocal + SAP
        video = images.confocal if args.show == "confocal" else images.confocal_sap
        picture = filled(video)
        image_s += time.perf_counter() - start
        white = float(np.percentile(picture, 99.5)) if white is None else white
        u8 = to_display_u8(np.clip(picture, 0, None), white=white)
        write_png(out / "video" / f"frame_{session.trial:06d}.png", u8)
        if writer is None:
            writer = cv2.VideoWriter(str(out / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"),
                                     max(1.0, args.rate_hz / args.every), u8.shape[::-1], False)
        writer.write(u8)
        entry = {"trial": session.trial - 1, "depth_mm": session.focal_plane.depth_mm,
                 "file": f"video/frame_{session.trial:06d}.png"}
        truth = None if bench is None else bench.truth_at((session.trial - 1) / session.rate_hz,
                                                          depth_mm=session.focal_plane.depth_mm)
        if truth is not None and truth.target_image.any():   # the target where it is now
            entry["ncc_with_target_now"] = ncc(video.image, truth.target_image, video.valid)
        shown.append(entry)
    progress.close()
    if writer is not None:
        writer.release()
    n_images = max(1, len(shown))
    report = {"schema": "sac-live-report", "rig": args.rig, "scene": args.scene,
              "moving": bench is not None and bench.moving, "trials": session.trial,
              "window": session.window, "pattern": patterns.params, "rate_hz": args.rate_hz,
              "dlp": session.dlp, "devices": {"projector": args.projector or "sim",
                                              "camera": args.camera or "sim"},
              "benches_built": None if bench is None else bench.benches_built,
              "update_ms_per_trial": 1e3 * session.update_s / max(1, session.trial),
              "image_ms": 1e3 * image_s / n_images,
              "images": shown}
    write_json(out / "live.json", report, what="live report")
    record_outputs(args, out)
    if args.save_ring:
        session.save_ring(Path(args.save_ring))
    if not args.quiet:
        print(f"sac live: {session.trial} trials, {len(shown)} video frames in {out}; update "
              f"{report['update_ms_per_trial']:.2f} ms/trial, image {report['image_ms']:.1f} ms "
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
    p.add_argument("--out", required=True, help="output folder (video frames, video.avi, live.json)")
    add_quiet_argument(p)
    p.set_defaults(func=_live)

"""``sac bench new|show|check FILE``: write, read and measure a bench file.

``new`` writes a bench from device specs (none: the simulated bench); ``show`` validates one
and prints its devices with what this machine offers (screens, pylon cameras); ``check`` opens
every device, shows frame-id cards, captures them, and prints what it measured: frame size and
bit depth, latency through the frame-id code, a recommended settle time, late or mismatched
frames and the presentation intervals (``--json`` writes them too).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from engine.cli.numbers import integer, number
from engine.storage.limits import MAX_RETRIES, MAX_SETTLE_S, MAX_TIMEOUT_S
from engine.cli.explain import add_command
from engine.errors import SacError
from engine.storage.atomic import write_json


def _new(args) -> int:
    from engine.bench.schema import Timing, bench_from_specs, save_bench
    from dataclasses import replace

    out = Path(args.file)
    if out.exists() and not args.force:
        raise SacError(f"{out} already exists (--force replaces it)")
    spec = bench_from_specs(rig=args.rig, calibration=args.calib, projector=args.projector,
                            camera=args.camera, name=args.name or out.stem, scene=args.scene,
                            seed=args.seed, exposure_s=args.exposure_s, gain=args.gain,
                            pixel_format=args.pixel_format, trigger=args.trigger)
    spec = replace(spec, timing=Timing(args.settle_s, args.timeout_s, args.timeout_s, args.retries))
    save_bench(out, spec)
    print(f"wrote {out}; next: sac bench check {out}", file=sys.stderr)
    return 0


def _available(spec) -> list[str]:
    lines = []
    if spec.projector.adapter == "fullscreen":
        try:
            from engine.devices.fullscreen import available_screens

            names = [f"{n} {w}x{h}" for n, (w, h), _ in available_screens()]
            lines.append("screens here: " + (", ".join(names) or "none"))
        except SacError as exc:
            lines.append(f"screens here: unknown ({exc})")
    if spec.camera.adapter == "opencv":
        from engine.devices.opencv_probe import probe_opencv_cameras

        found = [f"{c['index']} ({c['shape'][1]}x{c['shape'][0]})"
                 for c in probe_opencv_cameras() if c["ok"]]
        lines.append("opencv cameras here: " + (", ".join(found) or "none"))
    if spec.camera.adapter == "pylon":
        try:
            from engine.devices.pylon_camera import available_cameras

            found = [f"{c['serial']} ({c['model']})" for c in available_cameras()]
            lines.append("pylon cameras here: " + (", ".join(found) or "none"))
        except SacError as exc:
            lines.append(f"pylon cameras here: {exc}")
    return lines


def _show(args) -> int:
    from engine.bench.devices import bench_formats
    from engine.bench.schema import load_bench

    spec = load_bench(args.file)
    formats = bench_formats(spec)
    print(f"bench {spec.name!r} ({args.file})")
    print(f"rig: {spec.rig}; calibration: {spec.calibration or 'none (simulator truth)' if spec.simulated else spec.calibration or 'none yet'}")
    print("projector: " + json.dumps(spec.projector.to_dict())
          + f" takes {formats.projector_format.array_shape} {formats.projector_format.dtype}")
    print("camera: " + json.dumps(spec.camera.to_dict())
          + f" gives {formats.camera_format.array_shape} {formats.camera_format.dtype}")
    if spec.projector.settings.get("response") is not None:
        print(f"projector response {json.dumps(spec.projector.settings['response'])} stated here: "
              "it wins over the calibration's measured one")
    if spec.simulated:
        print(f"simulation: scene {spec.simulation['scene']}, seed {spec.simulation['seed']}")
    t = spec.timing
    print(f"timing: settle {t.settle_s:g} s, capture time-out {t.capture_timeout_s:g} s, present "
          f"time-out {t.present_timeout_s:g} s, {t.max_retries} retries")
    for line in _available(spec):
        print(line)
    return 0


def _check(args) -> int:
    from engine.bench.check import check_bench_file
    from engine.bench.schema import load_bench

    spec = load_bench(args.file)
    report, notes = check_bench_file(spec, cards=args.cards)
    for line in report.lines():
        print(line)
    for note in notes:
        print(f"note: {note}")
    if args.json:
        write_json(Path(args.json), report.to_dict(), what="bench report")
    if not report.ok:
        raise SacError(f"bench {spec.name!r} failed its check: {report.problems[0]}")
    if report.recommended_settle_s > spec.timing.settle_s:
        print(f"set timing.settle_s to {report.recommended_settle_s:.3f} in {args.file} "
              f"(now {spec.timing.settle_s:g})")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "bench", summary="write, show and check bench files (which "
                    "devices make up a bench)",
                    example=["sac bench new lab.json --projector fullscreen:HDMI-1 --camera "
                             "pylon:40012345 --calib calib.json",
                             "sac bench check lab.json"])
    sub = p.add_subparsers(dest="bench_command", metavar="ACTION", parser_class=type(p),
                           help="new (write a bench file), show (validate and print it), check "
                                "(open and measure its devices)")
    new = add_command(sub, "new", summary="write a bench file from device specs",
                      example="sac bench new lab.json --projector fullscreen:HDMI-1 --camera opencv:0")
    new.add_argument("file", help="the bench file to write")
    new.add_argument("--rig", default="demo", help="a shipped rig name or a rig JSON file")
    new.add_argument("--calib", default=None, help="measured calibration JSON of the rig")
    new.add_argument("--projector", default=None, help="null or fullscreen:SCREEN; none: simulated")
    new.add_argument("--camera", default=None,
                     help="opencv:SOURCE, folder:PATH or pylon:SERIAL; none: simulated")
    new.add_argument("--scene", default="soldier", help="scene of the simulated bench")
    new.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="noise seed of the simulated bench")
    new.add_argument("--exposure-s", type=number(positive=True, high=3600.0, unit="s"), default=None, help="camera exposure in s")
    new.add_argument("--gain", type=number(low=0.0, high=1e6), default=None, help="camera gain (camera's units)")
    new.add_argument("--pixel-format", default=None, help="Mono8, Mono12, BayerRG8...")
    new.add_argument("--trigger", default=None, help="software, free or line1...")
    new.add_argument("--settle-s", type=number(low=0.0, high=MAX_SETTLE_S, unit="s"), default=0.0, help="wait after each frame in s")
    new.add_argument("--timeout-s", type=number(positive=True, high=MAX_TIMEOUT_S, unit="s"), default=5.0, help="capture/present time-out in s")
    new.add_argument("--retries", type=integer(low=0, high=MAX_RETRIES), default=3, help="failed captures allowed per step")
    new.add_argument("--name", default=None, help="the bench's name (default: the file's stem)")
    new.add_argument("--force", action="store_true", help="replace an existing file")
    new.set_defaults(func=_new)
    show = add_command(sub, "show", summary="validate a bench file and print its devices",
                       example="sac bench show lab.json")
    show.add_argument("file", help="the bench file (or a shipped name: simulated)")
    show.set_defaults(func=_show)
    check = add_command(sub, "check", summary="open the devices, capture frame-id cards, print "
                        "latency, settle time and late frames", example="sac bench check lab.json")
    check.add_argument("file", help="the bench file (or a shipped name: simulated)")
    check.add_argument("--cards", type=integer(low=1, high=1024), default=10, help="frame-id cards to show")
    check.add_argument("--json", default=None, help="also write the measurements to this file")
    check.set_defaults(func=_check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

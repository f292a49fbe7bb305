"""``sac calibrate``: measure a rig's calibration from images and save it.

On the simulated bench by default (the screen and the checker board are moved by building a
new bench per station); with ``--projector``/``--camera`` specs on hardware, where the operator
is asked to place the screen or the board at each depth, is shown what each station's captures
detected (regions, decoded fraction, checker corners; ``engine.calib.detections``) and accepts
or retakes it (``--review`` does the same on the simulated bench).
"""

from __future__ import annotations

from engine.cli.numbers import integer, number, number_list
from engine.storage.limits import MAX_CALIBRATION_DEPTHS, MAX_LENGTH_MM

# further screen/board stations, mm in front of the vergence point (the rig's focal distance
# is checked once the rig is loaded: engine.calib.procedure.check_depths)
DEPTHS_TYPE = number_list(positive=True, high=MAX_LENGTH_MM, unit="mm",
                          max_count=MAX_CALIBRATION_DEPTHS, distinct=True)
from engine.cli.explain import add_command, add_quiet_argument
from engine.cli.progress import ProgressLine
from engine.cli.bench_args import add_bench_argument
from engine.errors import SacError


def _hardware_stations(bench, layout):
    from engine.bench.devices import BenchFormats, bench_devices
    from engine.bench.stations import operator_stations, terminal_ask, terminal_review

    projector, camera = bench_devices(bench, BenchFormats(layout.projector_format,
                                                          layout.camera_format, layout.frame_id))
    return operator_stations(projector, camera, terminal_ask, settle_s=bench.timing.settle_s,
                             frame_id=layout.frame_id, review=terminal_review)


def calibration_stages(args, layout, depths_mm, *, radiometry: bool, label: str = "calibrate"):
    """(stage callback for ``calibrate(progress=...)``, finish): stages counted, with an ETA."""
    from engine.calib.procedure import stage_count

    line = ProgressLine(stage_count(layout, depths_mm=depths_mm, radiometry=radiometry),
                        label=label, unit="stages", min_interval_s=0, enabled=not args.quiet)
    started = []

    def stage(message: str) -> None:  # a stage's message comes as it starts (again on a retake)
        line.update(min(len(started), line.total - 1), note=message)
        started.append(message)

    return stage, lambda: line.update(line.total, note="fits done")


def _offline(args):
    """Calibrate from a plan folder filled by other software (``sac plan --calibration``)."""
    from engine.bench.calib_plan import plan_stations
    from engine.calib.procedure import calibrate

    if args.projector or args.camera or args.bench:
        raise SacError("--from calibrates from saved captures: give it without devices")
    if args.phase_steps:
        raise SacError("--phase-steps: a plan folder holds the Gray codes it planned, no fringes; "
                       "calibrate from it without --phase-steps")
    from engine.bench.frame_check import checked_stations

    stations, layout, options = plan_stations(args.from_dir)
    stations = checked_stations(stations, layout.frame_id, offline=True)
    stage, finish = calibration_stages(args, layout, options["depths_mm"], radiometry=options["radiometry"])
    calibration = calibrate(stations, layout, depths_mm=options["depths_mm"],
                            board_square_mm=options["board_square_mm"],
                            radiometry=options["radiometry"], code_regions=layout.projector_regions,
                            progress=stage)
    finish()
    stations.finished()
    return calibration


def _calibrate(args) -> int:
    from engine.calib.io import save_calibration
    from engine.calib.procedure import calibrate, compare_with_truth, layout_of_rig
    from engine.devices.sim_stations import simulated_stations

    from pathlib import Path

    import os

    folder = Path(args.out).resolve().parent
    if not folder.is_dir():  # before minutes of captures, not after
        raise SacError(f"--out {args.out}: folder {folder} does not exist")
    if Path(args.out).is_dir():
        raise SacError(f"--out {args.out} is a folder; give the calibration file's name")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise SacError(f"--out {args.out}: folder {folder} is not writable; pick another --out")
    depths = args.depths
    from engine.cli.bench_args import bench_of_args

    if args.from_dir:
        calibration = _offline(args)
        bench = None
    else:
        bench = bench_of_args(args)
        layout = layout_of_rig(bench.rig_path)
        if bench.simulated:
            from engine.bench.frame_check import checked_stations

            stations = checked_stations(simulated_stations(bench.rig_path, seed=bench.simulation["seed"]),
                                        layout.frame_id)
            if args.review:
                from engine.bench.stations import terminal_review

                stations.review = terminal_review
        else:
            stations = _hardware_stations(bench, layout)
        stage, finish = calibration_stages(args, layout, depths, radiometry=not args.no_radiometry)
        calibration = calibrate(stations, layout, depths_mm=depths, board_square_mm=args.square_mm,
                                radiometry=not args.no_radiometry, phase_steps=args.phase_steps,
                                progress=stage)
        finish()
    retaken = getattr(stations, "retaken", None) if not args.from_dir else None
    if retaken is not None and retaken():
        print(f"{retaken()} calibration captures showed another frame and were taken again")
    save_calibration(args.out, calibration)
    # per-point residuals of each device's fit (Gray-code centroids: integer codes scatter by
    # ~0.3 px); projectors add the coaxial map's. The homographies themselves are far tighter.
    print("device  residual mean / max, reference px")
    for name, e in calibration.errors.items():
        if "mean_ref_px" in e:
            print(f"{name:6s}  {e['mean_ref_px']:.3f} / {e['max_ref_px']:.3f}")
    p = calibration.errors["parallax"]
    print(f"focal distance {p['focal_distance_mm']:.1f} mm, parallax residual {p['residual_px']:.3f} px")
    if bench is not None and bench.simulated:
        from engine.sim.truth import calibration_from_truth

        cmp = compare_with_truth(calibration, calibration_from_truth(stations.geometry))
        print(f"against the simulator's truth: mean {cmp['mean_ref_px']:.3f} ref px, max "
              f"{cmp['max_ref_px']:.3f}, region IoU >= {cmp['min_iou']:.3f}, parallax "
              f"{100 * cmp['parallax_rel_err']:.2f} %")
    print(f"wrote {args.out}")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "calibrate", summary="measure a rig's calibration from images",
                    example=["sac calibrate --rig demo --out out/calib.json",
                             "sac calibrate --rig paper --projector fullscreen:HDMI-1 --camera opencv:0 "
                             "--out calib.json"],
                    details="On the simulated bench by default; with --projector and --camera "
                            "the operator places the screen and the board at each depth. See "
                            "docs/calibration.md.")
    p.add_argument("--rig", default=None,
                   help="a shipped rig name (sac rigs) or a rig JSON file (default: demo, or the bench's)")
    p.add_argument("--out", required=True, help="the calibration JSON to write")
    p.add_argument("--depths", type=DEPTHS_TYPE, default=[40.0, 80.0],
                   help="further screen/board depths in mm, comma-separated (default: 40,80)")
    p.add_argument("--square-mm", type=number(positive=True, high=1000.0, unit="mm"), default=5.0, help="the checker board's square size, mm")
    p.add_argument("--no-radiometry", action="store_true", help="skip the response curves")
    p.add_argument("--review", action="store_true",
                   help="show what each station's captures detected and ask to accept or retake "
                        "(always on with real devices)")
    p.add_argument("--phase-steps", type=integer(low=0, high=64), default=0,
                   help="N >= 3: N-step phase-shift fringes after the Gray code at each further "
                        "depth, for sub-pixel parallax homographies (0: Gray codes alone)")
    p.add_argument("--projector", default=None, help="hardware projector spec (e.g. fullscreen:HDMI-1)")
    p.add_argument("--camera", default=None, help="hardware camera spec (e.g. opencv:0)")
    add_bench_argument(p)
    p.add_argument("--from", dest="from_dir", default=None, metavar="DIR",
                   help="calibrate offline from a plan folder (sac plan --calibration) whose "
                        "frames/ holds the captures")
    p.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="simulated bench noise seed")
    add_quiet_argument(p)
    p.set_defaults(func=_calibrate)

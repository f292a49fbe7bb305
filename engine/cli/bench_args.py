"""``--bench FILE`` for the commands that drive devices (acquire, calibrate, sweep).

A run names its devices either by a bench file or by ``--projector``/``--camera`` specs (the
simulated bench when neither is given); both ways become one ``BenchSpec``, recorded whole in
the session manifest so that ``--resume`` reopens exactly those devices.
"""

from __future__ import annotations

from pathlib import Path

from engine.errors import SacError


def add_bench_argument(parser) -> None:
    parser.add_argument("--bench", default=None,
                        help="bench file naming the devices (sac bench new); default: the "
                             "simulated bench, or the --projector/--camera specs")


def bench_of_args(args):
    """The ``BenchSpec`` a command's arguments name (``--bench`` or the device specs)."""
    from engine.bench.schema import bench_from_specs, load_bench

    if getattr(args, "bench", None):
        if getattr(args, "projector", None) or getattr(args, "camera", None):
            raise SacError("--bench names the devices: give it without --projector/--camera")
        spec = load_bench(args.bench)
        if getattr(args, "rig", None) not in (None, spec.rig):
            raise SacError(f"--rig {args.rig} differs from the bench's rig {spec.rig!r}; "
                           "drop --rig (the bench file says which rig it is)")
        return spec
    return bench_from_specs(rig=getattr(args, "rig", None) or "demo",
                            calibration=getattr(args, "calib", None),
                            projector=getattr(args, "projector", None),
                            camera=getattr(args, "camera", None),
                            scene=getattr(args, "scene", None) or "soldier",
                            seed=int(getattr(args, "seed", 0) or 0))


def rig_and_calibration(spec, calib: str | None = None):
    """(rig JSON snapshot, Calibration) of a bench; ``calib`` overrides the bench's file."""
    from dataclasses import replace

    from engine.bench.devices import bench_calibration
    from engine.rigs.schema import load_rig_document

    if calib:  # given on the command line: relative to the working folder, not the bench's
        spec = replace(spec, calibration=str(Path(calib).resolve()))
    return load_rig_document(spec.rig_path), bench_calibration(spec)

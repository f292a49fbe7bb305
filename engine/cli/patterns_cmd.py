"""``sac patterns``: generate a pattern sequence, print its quality metrics, write a preview.

Examples::

    sac patterns --family permuted --trials 16 --tile-px 8 --margin-px 1 --fill 0.5 \
        --seed 3 --shape 256x256 --out strip.png
    sac patterns --design rig --rig demo --depth-range=-40:40 --trials 12 --tile-px 8 \
        --margin-px 1

``--design rig`` builds the ``designed`` family for the rig's calibration (``--calib``, else
the simulator's true geometry) over the depth range and prints its prediction
(``engine.patterns.designer``) before the metrics.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from engine.cli.pattern_options import (add_grid_offsets_argument, add_tile_arguments, depth_range,
                                       grid_offsets_option)
from engine.cli.numbers import integer, number
from engine.storage.limits import MAX_TRIALS, check_image_shape
from engine.cli.explain import add_command
from engine.errors import SacError
from engine.patterns import FAMILIES, generate
from engine.patterns.families import cli_options
from engine.patterns.metrics import metrics

#: Preview grey levels: dark, lit margin, extracted.
PREVIEW_LEVELS = (0, 110, 255)
SEPARATOR_PX = 4


def parse_shape(text: str) -> tuple[int, int]:
    """"ROWSxCOLS" -> (rows, cols)."""
    try:
        rows, cols = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SacError(f"--shape must be ROWSxCOLS (e.g. 256x256), got {text!r}") from None
    return check_image_shape((rows, cols), name="--shape")


def preview_strip(seq, *, max_trials: int = 8) -> np.ndarray:
    """uint8 (rows, n * (cols + sep) - sep): the first trials side by side; extraction
    white, lit margins grey, dark black; separators mid-grey."""
    rows, cols = seq.shape_rc
    n = min(len(seq), max_trials)
    strip = np.full((rows, n * (cols + SEPARATOR_PX) - SEPARATOR_PX), 64, np.uint8)
    for t in range(n):
        lit, extract = seq.trial(t)
        tile = np.full(seq.shape_rc, PREVIEW_LEVELS[0], np.uint8)
        tile[lit] = PREVIEW_LEVELS[1]
        tile[extract] = PREVIEW_LEVELS[2]
        if not seq.is_binary:
            tile = np.rint(seq.image(t) * 255).astype(np.uint8)
        strip[:, t * (cols + SEPARATOR_PX):t * (cols + SEPARATOR_PX) + cols] = tile
    return strip


def _option_dest(option) -> str:
    return option.cli.lstrip("-").replace("-", "_")


def _designed(args):
    """(shape, options, prediction lines) of ``--design rig``."""
    from engine.cli.acquire_cmd import load_rig_and_calibration
    from engine.patterns.designer import design_for_rig, predicted_residual

    if args.family not in (None, "designed"):
        raise SacError(f"--design rig builds the designed family; drop --family {args.family}")
    if args.depth_range is None or args.trials is None:
        raise SacError("--design rig needs --depth-range=LO:HI (mm from the focal plane) and "
                       "--trials (its budget)")
    _, calibration = load_rig_and_calibration(args.rig, args.calib)
    shape = tuple(calibration.ref_shape_rc)
    if args.shape is not None and parse_shape(args.shape) != shape:
        raise SacError(f"--shape {args.shape}: the design is on the calibration's reference grid "
                       f"{shape[0]}x{shape[1]}; drop --shape")
    cameras = None if args.camera is None else [args.camera]
    if args.camera is not None and not 0 <= args.camera < len(calibration.cameras):
        raise SacError(f"--camera {args.camera}: the rig has cameras 0..{len(calibration.cameras) - 1}")
    design = design_for_rig(calibration, depth_range_mm=args.depth_range, trials=args.trials,
                            tile_px=args.tile_px, cameras=cameras, exact=args.exact)
    lines = design.lines()
    seq = generate("designed", shape_rc=shape, trials=args.trials, tile_px=args.tile_px,
                   margin_px=args.margin_px, seed=args.seed, **design.options)
    rival = generate("pseudo-random", shape_rc=shape, trials=args.trials, tile_px=args.tile_px,
                     margin_px=args.margin_px, seed=args.seed)
    cam = calibration.central_camera() if args.camera is None else args.camera
    lo, hi = design.depth_range_mm
    for depth in np.linspace(lo, hi, 5)[[1, 3, 4]]:
        r = predicted_residual(seq, calibration, float(depth), camera=cam)
        q = predicted_residual(rival, calibration, float(depth), camera=cam)
        lines.append(f"predicted residual at {depth:+.1f} mm, camera {cam}: mean {np.nanmean(r):+.4f} "
                     f"sd {np.nanstd(r):.4f} (pseudo-random: {np.nanmean(q):+.4f} sd {np.nanstd(q):.4f})")
    return shape, design.options, lines, seq


def run(args) -> int:
    if args.design:
        shape, _, lines, seq = _designed(args)
        for line in lines:
            print(line)
    else:
        if args.family is None:
            raise SacError("sac patterns needs --family (or --design rig)")
        options = {o.name: getattr(args, _option_dest(o)) for _, o in cli_options()
                   if getattr(args, _option_dest(o)) is not None}
        seq = generate(args.family, shape_rc=parse_shape(args.shape or "256x256"), trials=args.trials,
                       tile_px=args.tile_px, margin_px=args.margin_px, fill=args.fill,
                       seed=args.seed, **options, **grid_offsets_option(args))
    summary = {"family": seq.family, "fill": seq.fill, **metrics(seq).summary(below_k=args.below)}
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        for key, value in summary.items():
            print(f"{key:>18}: {value:.4g}" if isinstance(value, float) else f"{key:>18}: {value}")
    if args.out:
        out = Path(args.out)
        if not out.parent.is_dir():
            raise SacError(f"--out folder {str(out.parent)!r} does not exist")
        if not cv2.imwrite(str(out), preview_strip(seq, max_trials=args.preview_trials)):
            raise SacError(f"--out {str(out)!r}: could not write the image (use .png)")
        print(f"{'preview':>18}: {out}")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "patterns", summary="generate illumination patterns and measure them",
                    example="sac patterns --family sinuous --trials 32 --tile-px 16 --margin-px 2 "
                            "--out out/strip.png",
                    details="Generate a pattern sequence on the reference grid, print its quality "
                            "metrics, write a preview strip (docs/patterns.md).")
    p.add_argument("--family", default=None, choices=FAMILIES, help="pattern family")
    p.add_argument("--design", default=None, choices=("rig",),
                   help="design the patterns for a rig (the designed family): --rig/--calib, "
                        "--depth-range, --trials")
    p.add_argument("--rig", default=None, help="--design: a shipped rig name or a rig JSON file (default demo)")
    p.add_argument("--calib", default=None, help="--design: calibration JSON (default: the rig's true geometry)")
    p.add_argument("--depth-range", type=depth_range, default=None, metavar="LO:HI",
                   help="--design: depths off the focal plane to design for, mm (write --depth-range=-40:40)")
    p.add_argument("--camera", type=integer(low=0, high=4095), default=None,
                   help="--design: design for one camera's confocal image (default: every camera)")
    p.add_argument("--exact", action="store_true",
                   help="--design: refuse a budget that leaves a predicted off-plane residual")
    p.add_argument("--trials", type=integer(low=1, high=MAX_TRIALS), default=None,
                   help="number of trials N (default: the family's own)")
    add_tile_arguments(p, tile_px=8, margin_px=0)
    p.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="pattern seed")
    p.add_argument("--shape", default=None, help="reference grid ROWSxCOLS, px (default 256x256)")
    add_grid_offsets_argument(p)
    for _, option in cli_options():  # each family's own parameters, from the families table
        kind = {"int": lambda o: integer(low=o.low, high=o.high),
                "float": lambda o: number(low=o.low, high=o.high, positive=o.positive,
                                          unit=o.unit)}.get(option.kind)
        p.add_argument(option.cli, type=kind(option) if kind else str, default=None, help=option.help)
    p.add_argument("--below", type=integer(low=1, high=MAX_TRIALS), default=4, help="count tiles extracted in < BELOW trials")
    p.add_argument("--out", default=None, help="preview strip PNG")
    p.add_argument("--preview-trials", type=integer(low=1, high=1024), default=8, help="trials shown in the preview strip")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=run)

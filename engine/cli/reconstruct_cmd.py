"""``sac reconstruct SESSION``: reprocess a saved session offline."""

from __future__ import annotations

import json
from pathlib import Path

from engine.cli.numbers import number
from engine.cli.explain import add_command, add_format_argument, add_quiet_argument, record_outputs
from engine.cli.progress import ProgressLine
from engine.demo.outputs import product_images, write_outputs
from engine.errors import SacError
from engine.storage.outputs import check_output_folder, output_folder
from engine.pipeline.products import MATTE_HI, MATTE_LO, make_products, result_mattes


def _reconstruct(args) -> int:
    from engine.pipeline.replay import replay
    from engine.sessions.reader import open_session

    folder = Path(args.session)
    out = Path(args.out) if args.out else folder.parent / f"{folder.name}-reconstruction"
    if out.resolve() == folder.resolve() or folder.resolve() in out.resolve().parents:
        raise SacError(f"--out {out} must lie outside the session folder (sessions are never modified)")
    check_output_folder(out)  # before the reconstruction, not after it
    session = open_session(folder)
    line = ProgressLine(len(session.plan), label="reconstruct", enabled=not args.quiet)
    listener = replay(session, on_step=lambda step, frame: line.advance())
    products = make_products(listener, estimator=args.estimator)
    mattes = result_mattes(products, lo=args.matte_lo, hi=args.matte_hi)
    report = {"session": str(folder), "trials": listener.accumulator.trial_count,
              "pattern": listener.patterns.params, "depth_mm": listener.focal_plane.depth_mm,
              "tilt_deg": [listener.focal_plane.tilt_rows_deg, listener.focal_plane.tilt_cols_deg],
              "camera": products.camera, "estimator": products.estimator,
              "calibration": listener.calibration.source}
    with output_folder(out):
        write_outputs(out, product_images(products, mattes), report,
                      ref_px_mm=listener.calibration.ref_px_mm, format=args.format)
        record_outputs(args, out)
    print(json.dumps(report))
    values = "float32 TIFF" if args.format == "tiff" else "one OME-Zarr store images.ome.zarr"
    print(f"wrote {out}/ (contact-sheet.png, report.json, made-by.json, images as PNG and {values})")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "reconstruct", summary="reprocess a saved session into images",
                    example="sac reconstruct out/session --out out/recon",
                    details="Reads a session written by sac acquire (or a plan folder filled by "
                            "other software) without modifying it.")
    p.add_argument("session", help="a session folder written by sac acquire (or a plan folder filled by other software)")
    p.add_argument("--out", default=None, help="output folder (default: SESSION-reconstruction beside it)")
    p.add_argument("--estimator", default="normalized", choices=("normalized", "differential", "paper_eq"),
                   help="confocal estimator (docs/estimators.md)")
    p.add_argument("--matte-lo", type=number(low=0.0, high=10.0), default=MATTE_LO,
                   help="confocal / floodlit ratio at and below which the holdout matte is 0")
    p.add_argument("--matte-hi", type=number(low=0.0, high=10.0), default=MATTE_HI,
                   help="confocal / floodlit ratio at and above which the holdout matte is 1")
    add_format_argument(p)
    add_quiet_argument(p)
    p.set_defaults(func=_reconstruct)

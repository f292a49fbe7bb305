"""``sac refocus``: synthetic aperture photography from posed photographs (camera arrays, drones).

Reads the poses (AOS JSON, instant-ngp / nerfstudio transforms.json, or a COLMAP text or binary
model) and the images they name, registers every view
to the reference plane exactly, and writes the SAP image of each focal plane: ``stack-sap.tif``
(K float32 pages, NaN where no view sees the plane), a PNG per depth and ``refocus.json``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from engine.cli.numbers import number
from engine.cli.explain import add_command, add_quiet_argument, record_outputs
from engine.cli.progress import ProgressLine
from engine.errors import SacError
from engine.geometry.plane_induced import focal_plane_option
from engine.storage.limits import check_image_shape


def parse_refocus_depths(text: str):
    """One depth ``D`` or a series ``A:B:STEP`` (mm)."""
    from engine.sweep.depths import parse_depths

    if ":" not in str(text):
        text = f"{text}:{text}:1"
    return parse_depths(text, min_count=1)


def _refocus(args) -> int:
    import numpy as np

    from engine.imageio import write_preview_png
    from engine.recon.posed import posed_calibration, refocus_stack
    from engine.storage.atomic import write_json
    from engine.storage.outputs import check_output_folder, output_folder
    from engine.sweep.stack import write_stack

    depths = parse_refocus_depths(args.depths)
    tilted = focal_plane_option(0.0, args.tilt)  # refuses a tilt of 80 degrees or more
    out = check_output_folder(args.out)
    loading = ProgressLine(1, label="refocus: reading views", unit="views", enabled=not args.quiet)
    ref_shape = None
    if args.ref_shape:
        try:
            ref_shape = tuple(int(v) for v in args.ref_shape.split(","))
        except ValueError:
            ref_shape = ()
        if len(ref_shape) != 2 or min(ref_shape) < 2:
            raise SacError(f"--ref-shape must be ROWS,COLS (2..16384), got {args.ref_shape!r}")
        check_image_shape(ref_shape, name="--ref-shape")
    calibration, frames = posed_calibration(
        args.poses, args.images, fov_deg=args.fov_deg, units_mm=args.units_mm,
        plane_distance=args.plane_distance, ref_px_mm=args.ref_px_mm, ref_shape_rc=ref_shape,
        depth_count=len(depths), method=args.method,
        progress=lambda done, total: loading.update(done, total=total))
    loading.close()
    # every plane is checked before the long part (and before anything is written)
    for depth in depths:
        try:
            calibration.at_plane(tilted.at_depth(float(depth)))
        except SacError as exc:
            raise SacError(f"--depths {depth:g} / --tilt {tilted.tilt_rows_deg:g},"
                           f"{tilted.tilt_cols_deg:g}: {exc}") from None
    line = ProgressLine(len(depths), label="refocus", unit="depths", enabled=not args.quiet)
    pages = refocus_stack(frames, calibration, depths, focal_plane=tilted,
                          method=args.method, progress=lambda done, total: line.update(
                              done, note=f"{depths[done - 1]:g} mm"))
    line.close()
    with output_folder(out):
        write_stack(out / "stack-sap.tif", pages, ref_px_mm=calibration.ref_px_mm,
                    depths_mm=np.asarray(depths, float))
        finite = pages[np.isfinite(pages)]
        white = float(np.percentile(finite, 99.5)) if finite.size else 1.0
        black = float(np.percentile(finite, 0.5)) if finite.size else 0.0
        previews = []
        for depth, page in zip(depths, pages):
            name = f"sap_{depth:+.0f}mm.png"
            write_preview_png(out / name, page, white=white, black=black)
            previews.append(name)
        report = {"schema": "sac-refocus", "schema_version": 1, "poses": str(args.poses),
                  "images": str(args.images), "views": len(calibration.cameras),
                  "depths_mm": [float(d) for d in depths], "tilt_rows_deg": tilted.tilt_rows_deg,
                  "tilt_cols_deg": tilted.tilt_cols_deg, "method": args.method,
                  "ref_shape_rc": list(calibration.ref_shape_rc), "ref_px_mm": calibration.ref_px_mm,
                  "focal_distance_mm": calibration.focal_distance_mm,
                  "view_heights_mm": [round(float(d.height_mm), 3) for d in calibration.cameras],
                  "outputs": {"stack": "stack-sap.tif", "previews": previews}}
        write_json(out / "refocus.json", report, what="the refocus report")
        record_outputs(args, out)
    print(f"wrote {len(depths)} SAP images of {len(calibration.cameras)} views to "
          f"{out / 'stack-sap.tif'} (previews sap_*.png, refocus.json)", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "refocus",
                    summary="synthetic aperture photography from posed photographs (camera arrays, drones)",
                    example=["sac refocus --poses ../shared/data/aos-f0-forest/poses/poses_first30.json "
                             "--images ../shared/data/aos-f0-forest/images_ldr --fov-deg 50.8 "
                             "--depths 0:20000:2000 --out out/forest",
                             "sac refocus --poses sparse/0 --images images --depths=-200:200:50 "
                             "--method median --out out/refocus"],
                    details="Every view is sampled once, from its image through the exact "
                            "homography of each focal plane; depths are mm in front of the "
                            "reference plane (perpendicular to the mean viewing direction at "
                            "--plane-distance; AOS without it: the ground z = 0).")
    p.add_argument("--poses", required=True,
                   help="AOS JSON or transforms.json pose file, or a COLMAP model (folder with "
                        "cameras.txt/images.txt or cameras.bin/images.bin)")
    p.add_argument("--images", required=True, help="folder holding the images the poses name")
    p.add_argument("--depths", required=True,
                   help="D or A:B:STEP in mm in front of the reference plane (write --depths=-200:200:50 "
                        "when A is negative)")
    p.add_argument("--tilt", default=None,
                   help="ROWS,COLS degrees: the focal plane's depth grows down the rows / along the "
                        "columns by the tangent of these angles (default: no tilt)")
    p.add_argument("--method", default="mean", choices=("mean", "median", "trimmed"),
                   help="how the views are combined per pixel")
    p.add_argument("--fov-deg", type=number(low=1.0, high=170.0, unit="deg"), default=None,
                   help="field of view in degrees, for poses without intrinsics (overrides a "
                        "file's own): AOS the vertical field its renderer takes, otherwise the "
                        "horizontal one")
    p.add_argument("--units-mm", type=number(low=1e-6, high=1e9, unit="mm"), default=1000.0,
                   help="mm per world unit of the poses (1000: metres)")
    p.add_argument("--plane-distance", type=number(positive=True, high=1e9), default=None,
                   help="reference plane distance along the mean viewing direction from the "
                        "mean camera centre, world units (default: the median depth of COLMAP's "
                        "points3D, the ground z = 0 for AOS; required for transforms.json)")
    p.add_argument("--ref-px-mm", type=number(positive=True, high=1e6, unit="mm"), default=None,
                   help="reference pixel size, mm (default: the median ground resolution)")
    p.add_argument("--ref-shape", default=None,
                   help="ROWS,COLS of the reference grid (default: the images' size)")
    p.add_argument("--out", required=True, help="output folder")
    add_quiet_argument(p)
    p.set_defaults(func=_refocus)

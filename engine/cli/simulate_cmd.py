"""``sac simulate``: one physical camera frame of the simulated bench."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.cli.numbers import integer
from engine.cli.explain import add_command, add_quiet_argument, record_outputs
from engine.cli.progress import ProgressLine
from engine.errors import SacError
from engine.storage.outputs import check_output_folder, output_folder
from engine.imageio import read_image, write_preview_png
from engine.tiffio import write_tiff
from engine.sim.load import make_renderer


def projector_frame_from_arg(value: str, fmt) -> np.ndarray:
    """``flood``, ``black`` or an image file holding a physical projector frame."""
    if value == "flood":
        return np.full(fmt.array_shape, fmt.max_value, fmt.dtype)
    if value == "black":
        return np.zeros(fmt.array_shape, fmt.dtype)
    image = read_image(Path(value), what="projector frame")
    if image.ndim == 2:
        image = image[None]
    if image.shape != fmt.array_shape:
        raise SacError(f"projector frame {value} has shape {image.shape}, expected {fmt.array_shape} "
                       f"({fmt.count} frame(s) of {fmt.shape_rc[1]}x{fmt.shape_rc[0]})")
    if image.dtype != np.dtype(fmt.dtype):
        raise SacError(f"projector frame {value} has dtype {image.dtype}, expected {fmt.dtype}")
    return image


def _simulate(args) -> int:
    out = check_output_folder(args.out)
    renderer = make_renderer(args.rig, args.scene, seed=args.seed)
    frame = projector_frame_from_arg(args.projector_frame, renderer.rig.projector_format)
    line = ProgressLine(1, label="simulate", unit="frames", enabled=not args.quiet)
    line.update(0, note=f"rendering {args.scene} on {args.rig}")
    camera = renderer.render(frame)
    line.update(1)
    with output_folder(out):
        for index, image in enumerate(camera):
            stem = "camera" if len(camera) == 1 else f"camera-{index:02d}"
            write_tiff(out / f"{stem}.tif", image, axes="YX",
                       bit_depth=renderer.rig.spec.camera.bit_depth, what="camera frame")
            write_preview_png(out / f"{stem}.png", image,
                              white=float((1 << renderer.rig.spec.camera.bit_depth) - 1))
        record_outputs(args, out)
    print(f"wrote {len(camera)} camera frame(s) of {camera.shape[2]}x{camera.shape[1]} to {out}")
    return 0


def register(subparsers) -> None:
    p = add_command(subparsers, "simulate", summary="render a physical camera frame on the simulated bench",
                    example="sac simulate --rig demo --scene soldier --projector-frame flood --out out/sim",
                    details="Writes camera.tif (raw sensor values, uint16) and camera.png (preview).")
    p.add_argument("--rig", default="demo", help="a shipped rig name (sac rigs) or a rig JSON file")
    p.add_argument("--scene", default="screen", help="a shipped scene name (sac scenes) or a scene JSON file")
    p.add_argument("--projector-frame", default="flood",
                   help="flood, black, or an image file holding a physical projector frame")
    p.add_argument("--seed", type=integer(low=0, high=2**32 - 1), default=0, help="sensor noise seed")
    p.add_argument("--out", required=True, help="output folder")
    add_quiet_argument(p)
    p.set_defaults(func=_simulate)

"""Phase shift in calibration: camera-from-projector homographies against the simulator's truth,
Gray code alone vs Gray code + N-step phase shift.

On the simulated bench, projector 0's region shows the calibration's Gray code (and, for the
second figure, fringes along its columns and rows, ``engine.calib.phaseshift``) on the screen
at each depth; every virtual camera's homography camera -> projector 0 is fitted exactly as
the calibration fits it (``projector_from_camera``: Gray-code centroids, or every camera
pixel's sub-pixel phase coordinate) and compared with the true one over the camera's region
(10 x 10 points): the rms and the largest error over the 16 cameras, in projector px.

    PYTHONPATH=. python bench/bench_phase_calibration.py [--rig demo] [--depths 0,40,80] [--steps 4,8]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import cpu_model  # noqa: E402  (bench/timing.py)

from engine.calib.geometric import projector_from_camera  # noqa: E402
from engine.calib.graycode import decode_gray_code, gray_code_patterns  # noqa: E402
from engine.calib.phaseshift import decode_gray_and_phase, phase_calibration_patterns  # noqa: E402
from engine.calib.shots import in_frame, shoot  # noqa: E402
from engine.devices.sim_stations import simulated_stations  # noqa: E402
from engine.errors import SacError  # noqa: E402
from engine.geometry.homography import apply_homography, translation  # noqa: E402
from engine.resources import resource_path  # noqa: E402
from engine.sim.truth import calibration_from_truth  # noqa: E402


def rig_variant(rig: str, *, camera_scale: float = 1.0, projector_blur_px: float | None = None) -> dict:
    """The rig document with its camera's pixel count scaled (the field of view kept: at
    ``camera_scale`` 0.5 a camera pixel of the demo bench sees one projector pixel) and its
    projector's blur (sigma, projector px) replaced: a defocused projector."""
    doc = json.loads(resource_path("rigs", rig).read_text())
    doc["camera"]["size_rc"] = [int(round(v * camera_scale)) for v in doc["camera"]["size_rc"]]
    if projector_blur_px is not None:
        doc["projector"]["base_blur_px"] = float(projector_blur_px)
    return doc


def homography_errors(rig, depth_mm: float, steps_list, *, seed: int = 0, cameras=None) -> dict:
    """{"gray": (rms, max), steps: (rms, max), ...} in projector px over every camera (NaN where
    some camera decodes too few pixels to fit, as the calibration refuses it); ``rig`` a name
    or a rig document; ``cameras`` the indices compared (default all)."""
    stations = simulated_stations(rig, seed=seed)
    truth = calibration_from_truth(stations.geometry)
    at = truth.at_depth(depth_mm)
    p0 = truth.projectors[0]
    r0, c0, h, w = p0.region_rc
    fmt = truth.projector_format
    projector, camera = stations("screen", depth_mm)
    ids = itertools.count(1)
    gray = shoot(projector, camera, in_frame(gray_code_patterns((h, w), dtype=fmt.dtype), p0.region_rc, fmt),
                 ids)[:, 0]
    maps = {"gray": decode_gray_code(gray, proj_shape_rc=(h, w), min_contrast=8, name="P0 code")}
    for steps in steps_list:
        caps = shoot(projector, camera, in_frame(phase_calibration_patterns((h, w), steps=steps, dtype=fmt.dtype),
                                                  p0.region_rc, fmt), ids)[:, 0]
        maps[steps] = decode_gray_and_phase(gray, caps, proj_shape_rc=(h, w), steps=steps, min_contrast=8,
                                            name="P0 code and fringes")
    T = translation(c0, r0)
    p0_from_ref = np.asarray(at.projectors[0].frame_from_ref, float)
    out = {}
    for key, m in maps.items():
        errs, failed = [], False
        for k, (cam, cam_at) in enumerate(zip(truth.cameras, at.cameras)):
            if cameras is not None and k not in cameras:
                continue
            cr0, cc0, ch, cw = cam.region_rc
            try:
                fit = projector_from_camera(m, camera_region_rc=cam.region_rc, name=cam.name)
            except SacError:  # too few decoded pixels: the calibration would stop here
                failed = True
                continue
            g = np.linspace(0.05, 0.95, 10)
            q = np.array([[cc0 + a * cw, cr0 + b * ch] for a in g for b in g])
            H_true = p0_from_ref @ np.linalg.inv(np.asarray(cam_at.frame_from_ref, float))  # camera -> P0
            errs.append(np.linalg.norm(apply_homography(T @ fit.H, q) - apply_homography(H_true, q), axis=1))
        e = np.concatenate(errs) if errs else np.full(1, np.nan)
        out[key] = (np.nan, np.nan) if failed else (float(np.sqrt((e ** 2).mean())), float(e.max()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rig", default="demo")
    ap.add_argument("--depths", default="0,40,80")
    ap.add_argument("--steps", default="4")
    ap.add_argument("--camera-scale", default="1",
                    help="camera pixel counts relative to the rig's (1: 2 camera px per projector px on demo)")
    ap.add_argument("--projector-blur", default="0.5,2.5",
                    help="projector blur sigmas to try, projector px (demo's own: 0.5)")
    args = ap.parse_args()
    steps = [int(s) for s in args.steps.split(",")]
    print(f"CPU: {cpu_model()}")
    print(f"rig {args.rig}: camera -> projector 0 homographies vs truth, projector px (rms / max over 16 cameras)")
    for scale, blur in itertools.product((float(v) for v in args.camera_scale.split(",")),
                                         (float(v) for v in args.projector_blur.split(","))):
        doc = rig_variant(args.rig, camera_scale=scale, projector_blur_px=blur)
        print(f" camera {doc['camera']['size_rc'][1]}x{doc['camera']['size_rc'][0]} (x{scale:g}), "
              f"projector blur {blur:g} px")
        for depth in (float(v) for v in args.depths.split(",")):
            res = homography_errors(doc, depth, steps)
            line = f"  depth {depth:+5.1f} mm: Gray code {res['gray'][0]:.4f} / {res['gray'][1]:.4f}"
            for s in steps:
                line += f"   + {s}-step phase {res[s][0]:.4f} / {res[s][1]:.4f}"
            print(line)


if __name__ == "__main__":
    main()

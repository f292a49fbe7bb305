"""`sac refocus` on the real AOS F0 drone views against an independent exact warp.

For each depth, the independent model casts every reference pixel from the reference viewpoint
(the mean camera centre) onto the ground-parallel plane at that height, projects the point with
each view's own pose ``K [R | t]`` (numpy, per pixel), samples the view once (cv2.remap) and
averages the views that see it. `sac refocus` (run as a command) must agree with it: NCC,
sub-pixel offset (phase correlation) and sharpness (variance of the Laplacian) are printed.
"Before" is the former path: views rectified on the ground, then shifted by the plane +
parallax translation (every view at the mean height), resampled twice.

    PYTHONPATH=. python bench/bench_aos_refocus.py [--depths 0:20000:5000]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# the real data beside the checkout, or where SAC_SHARED_DATA says (a checkout elsewhere)
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
DATA = SHARED_DATA / "aos-f0-forest"
FOV_DEG = 50.815436217896945


def independent_stack(depths_mm, plane) -> tuple[np.ndarray, np.ndarray]:
    """(K, rows, cols) mean of the views warped once by the exact per-depth projection."""
    poses = json.loads((DATA / "poses" / "poses_first30.json").read_text())["images"]
    Ms = [np.array([[float(v) for v in row] for row in p["M3x4"]]) for p in poses]
    images = [cv2.imread(str(DATA / "images_ldr" / p["imagefile"].replace(".tiff", ".png")),
                         cv2.IMREAD_GRAYSCALE).astype(np.float32) for p in poses]
    # the AOS renderer (LFR/src/AOS.cpp): glm::perspective(fovy) over the 512 rows, a symmetric
    # frustum onto a texture with texel centres at (i + 0.5) / 512: the optical axis meets the
    # image between pixels 255 and 256, array coordinate 255.5
    f = 256 / np.tan(np.deg2rad(FOV_DEG) / 2)
    K = np.array([[f, 0, 255.5], [0, f, 255.5], [0, 0, 1.0]])
    centres = np.array([-M[:, :3].T @ M[:, 3] for M in Ms])
    c_ref = centres.mean(axis=0)
    rows, cols = plane.shape_rc
    cc, rr = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    ground = (plane.origin + cc[..., None] * plane.px * plane.col_axis
              + rr[..., None] * plane.px * plane.row_axis)  # world points, z = 0
    pages, valids = [], []
    for depth in depths_mm:
        z = -depth / 1000.0  # the cameras are at negative z: "in front" is towards -z
        t = (z - c_ref[2]) / (ground[..., 2] - c_ref[2])
        world = c_ref + t[..., None] * (ground - c_ref)
        total = np.zeros((rows, cols)); count = np.zeros((rows, cols))
        for M, image in zip(Ms, images):
            cam = world @ M[:, :3].T + M[:, 3]
            pix = cam @ K.T
            u = (pix[..., 0] / pix[..., 2]).astype(np.float32)
            v = (pix[..., 1] / pix[..., 2]).astype(np.float32)
            ok = (pix[..., 2] > 0) & (u >= 0) & (u <= 511) & (v >= 0) & (v <= 511)
            sample = cv2.remap(image, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            total += np.where(ok, sample, 0)
            count += ok
        pages.append(np.where(count > 0, total / np.maximum(count, 1), np.nan))
        valids.append(count)
    return np.array(pages, np.float32), np.array(valids)


def before_stack(calibration, frames, depths_mm) -> np.ndarray:
    """The former two-resampling, translation-only path (removed from the engine; written out
    here for the comparison): views rectified on the reference plane, then each shifted by its
    plane + parallax shift, validity shifted with the bilinear support."""
    from engine.recon.rectify import plan_rectification, rectify
    from engine.recon.sap import combine_views

    def refocus(views, shifts, valid):
        out, kept = np.empty_like(views), np.empty_like(valid)
        for k, (d_col, d_row) in enumerate(shifts):
            M = np.array([[1.0, 0.0, d_col], [0.0, 1.0, d_row]])
            size = views.shape[2], views.shape[1]
            cv2.warpAffine(views[k], M, size, dst=out[k],
                           flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_REPLICATE)
            # valid where every bilinear neighbour was (a 0 anywhere in the support spreads)
            moved = cv2.warpAffine(valid[k].astype(np.float32), M, size,
                                   flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            kept[k] = moved > 1 - 1e-6
        return out, kept

    flat = replace(calibration, cameras=tuple(replace(c, height_mm=None) for c in calibration.cameras),
                   projectors=tuple(replace(c, height_mm=None) for c in calibration.projectors))
    plan = plan_rectification(flat)
    views = rectify(frames, plan)
    pages = []
    for depth in depths_mm:
        moved, valid = (views, plan.valid) if depth == 0 else \
            refocus(views, [flat.parallax_shift_px(c, depth) for c in flat.cameras], plan.valid)
        sap = combine_views(moved, valid=valid)
        pages.append(np.where(sap.valid, sap.image, np.nan))
    return np.array(pages, np.float32)


def compare(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> dict:
    """NCC, phase-correlation offset (px) and Laplacian variance ratio a / b over ``mask``."""
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    ncc = float(np.corrcoef(a[inner], b[inner])[0, 1])
    fa = np.where(mask, a, np.nanmean(a[mask])).astype(np.float64)
    fb = np.where(mask, b, np.nanmean(b[mask])).astype(np.float64)
    window = cv2.createHanningWindow(fa.shape[::-1], cv2.CV_64F)
    (dx, dy), _ = cv2.phaseCorrelate(fa, fb, window)
    la = cv2.Laplacian(fa, cv2.CV_64F)[inner].var()
    lb = cv2.Laplacian(fb, cv2.CV_64F)[inner].var()
    return {"ncc": ncc, "offset_px": float(np.hypot(dx, dy)), "laplacian_ratio": float(la / lb)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depths", default="0:20000:5000")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from engine.calib.pose_core import fov_intrinsics
    from engine.calib.poses import read_aos_poses, reference_plane
    from engine.recon.posed import posed_calibration
    from engine.sweep.stack import read_stack

    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "engine.cli.main", "refocus", "--poses",
               str(DATA / "poses" / "poses_first30.json"), "--images", str(DATA / "images_ldr"),
               "--fov-deg", str(FOV_DEG), f"--depths={args.depths}", "--out", out, "--quiet"]
        subprocess.run(cmd, check=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
        report = json.loads((Path(out) / "refocus.json").read_text())
        sac = read_stack(Path(out) / "stack-sap.tif")
    depths = report["depths_mm"]
    poses = read_aos_poses(DATA / "poses" / "poses_first30.json")
    K = fov_intrinsics((512, 512), FOV_DEG, axis="rows")
    poses = [p.with_intrinsics(K, (512, 512)) for p in poses]
    plane = reference_plane(poses, point=np.zeros(3), normal=np.array([0.0, 0.0, 1.0]))
    exact, counts = independent_stack(depths, plane)
    calibration, frames = posed_calibration(DATA / "poses" / "poses_first30.json", DATA / "images_ldr",
                                            fov_deg=FOV_DEG)
    before = before_stack(calibration, frames, depths)
    heights = report["view_heights_mm"]
    print(f"aos-f0-forest: {report['views']} views, heights {min(heights) / 1000:.1f}..{max(heights) / 1000:.1f} m, "
          f"reference pixel {report['ref_px_mm']:.1f} mm")
    print(f"{'depth':>9} | sac refocus vs exact: NCC   offset px  Laplacian var ratio | "
          f"before (rectify + shift) vs exact: NCC   offset px  Laplacian ratio")
    for j, depth in enumerate(depths):
        mask = np.isfinite(sac[j]) & np.isfinite(exact[j]) & np.isfinite(before[j])
        now = compare(sac[j], exact[j], mask)
        old = compare(before[j], exact[j], mask)
        print(f"{depth / 1000:7.1f} m | {now['ncc']:28.6f} {now['offset_px']:10.4f} {now['laplacian_ratio']:10.4f}"
              f"          | {old['ncc']:38.6f} {old['offset_px']:10.4f} {old['laplacian_ratio']:10.4f}")


if __name__ == "__main__":
    main()

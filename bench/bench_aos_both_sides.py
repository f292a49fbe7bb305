"""The AOS forest flight moved so that its cameras lie on both sides of z = 0, refocused.

The world is translated by ``SHIFT_M`` along z (every camera centre with it, the images
unchanged): the 30 centres, 26..58 m above the ground, now sit at z = -18..+14 m, so the AOS
default reference plane z = 0 cuts through the flight and is refused; with ``--plane-distance``
the reference plane is perpendicular to the mean viewing direction, in front of every view.
Printed: the refusal without the option, then per depth the SAP image's registration offset
against an independent warp written from the AOS renderer's docs (``bench_pixel_convention``)
and the largest difference from the unmoved flight refocused with the same option.

    PYTHONPATH=. python bench/bench_aos_both_sides.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
DATA = SHARED_DATA / "aos-f0-forest"
FOV_DEG = 50.815436217896945
SHIFT_M = 40.0
PLANE_DISTANCE_M = 30.0
DEPTHS = "0:12000:12000"


def moved_poses(out: Path, shift_m: float = SHIFT_M, *, count: int = 30) -> tuple[Path, np.ndarray]:
    """The first ``count`` F0 poses with the world translated by ``shift_m`` along z
    (``t' = t - R s``; ``shift_m`` 0: unmoved). Returns the file and the centres' z."""
    data = json.loads((DATA / "poses" / "poses_first30.json").read_text())
    data["images"] = data["images"][:count]
    zs = []
    for entry in data["images"]:
        M = np.array([[float(v) for v in row] for row in entry["M3x4"]])
        M[:, 3] = M[:, 3] - M[:, :3] @ np.array([0.0, 0.0, shift_m])
        entry["M3x4"] = M.tolist()
        zs.append(float((-M[:, :3].T @ M[:, 3])[2]))
    out.write_text(json.dumps(data))
    return out, np.array(zs)


def sac_refocus(poses: Path, out: Path, *extra) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "engine.cli.main", "refocus", "--poses", str(poses),
                           "--images", str(DATA / "images_ldr"), "--fov-deg", str(FOV_DEG),
                           f"--depths={DEPTHS}", "--out", str(out), "--quiet", *map(str, extra)],
                          capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})


def independent(poses_path: Path, depths_mm, bench) -> np.ndarray:
    """The AOS-documented warp of every view onto sac's reference grid at each depth."""
    import cv2

    from engine.calib.pose_core import fov_intrinsics
    from engine.calib.poses import read_aos_poses
    from engine.recon.posed import reference_point
    from engine.calib.poses import reference_plane

    bench.SIZE_RC = (512, 512)
    bench.AOS_FOV_DEG = FOV_DEG
    poses = [p.with_intrinsics(fov_intrinsics((512, 512), FOV_DEG, axis="rows"), (512, 512))
             for p in read_aos_poses(poses_path)]
    point, normal, _ = reference_point("aos", poses, poses_path, PLANE_DISTANCE_M)
    plane = reference_plane(poses, point=point, normal=normal)
    views = [(p.name, p.R, p.center) for p in poses]
    images = {p.name: cv2.imread(str(DATA / "images_ldr" / (Path(p.name).stem + ".png")), cv2.IMREAD_GRAYSCALE)
              for p in poses}
    centres = np.array([c for _, _, c in views])
    return np.array([bench.independent_sap("aos", views, images, bench.plane_points(centres, plane, d, 1000.0))[0]
                     for d in depths_mm])


def run(tmp: Path, bench, *, count: int = 30) -> dict:
    """The figures: moved flight refused without the option (the command, in one line), then
    refocused with it (``posed_calibration`` + ``refocus_stack``, what the command runs) and
    compared with the documented warp and the unmoved flight."""
    from engine.recon.posed import posed_calibration, refocus_stack

    moved, zs = moved_poses(tmp / "moved.json", count=count)
    unmoved, _ = moved_poses(tmp / "unmoved.json", 0.0, count=count)
    refused = sac_refocus(moved, tmp / "refused")
    depths = [float(v) for v in DEPTHS.split(":")[:2]]
    stacks = {}
    for name, path in (("moved", moved), ("unmoved", unmoved)):
        calibration, frames = posed_calibration(path, DATA / "images_ldr", fov_deg=FOV_DEG,
                                                plane_distance=PLANE_DISTANCE_M, depth_count=len(depths))
        stacks[name] = refocus_stack(frames, calibration, depths)
    stack = stacks["moved"]
    exact = independent(moved, depths, bench)
    return {"z_range_m": (float(zs.min()), float(zs.max())), "refused_rc": refused.returncode,
            "refused": refused.stderr.strip(), "refused_out": (tmp / "refused").exists(),
            "depths_mm": depths,
            "offset_px": [bench.registration_offset_px(stack[j], exact[j]) for j in range(len(depths))],
            "finite": [float(np.isfinite(stack[j]).mean()) for j in range(len(depths))],
            "vs_unmoved": float(np.nanmax(np.abs(stack - stacks["unmoved"]))),
            "vs_unmoved_mean": float(np.nanmean(np.abs(stack - stacks["unmoved"])))}


def main() -> None:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "bench"))
    import bench_pixel_convention as bench
    from timing import cpu_model  # bench/timing.py, a sibling

    with tempfile.TemporaryDirectory() as tmp:
        f = run(Path(tmp), bench)
    print(f"AOS F0, 30 views moved by {SHIFT_M} m along z: camera centres z = {f['z_range_m'][0]:.1f}.."
          f"{f['z_range_m'][1]:.1f} m; CPU {cpu_model()}")
    print(f"without --plane-distance: rc {f['refused_rc']}: {f['refused']}")
    for depth, off, fin in zip(f["depths_mm"], f["offset_px"], f["finite"]):
        print(f"--plane-distance {PLANE_DISTANCE_M} --depths {depth:g}: offset vs the AOS-documented warp "
              f"{off:.1e} px, {fin:.0%} of the grid seen")
    print(f"difference from the unmoved flight: largest {f['vs_unmoved']:.2e}, mean "
          f"{f['vs_unmoved_mean']:.2e} grey levels (OpenCV quantises sample positions to 1/32 px)")


if __name__ == "__main__":
    main()

"""Camera arrays and drones: poses -> Calibration -> ``sac refocus``, on the real AOS F0 views.

The independent model (``bench/bench_aos_refocus.py``) projects every reference pixel's point
of the focal plane with each view's own pose, per pixel; ``sac refocus`` must agree with it
and be as sharp (one resampling).
"""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from engine.calib.poses import intrinsics_from_fov, read_aos_poses, read_colmap_poses, reference_plane
from engine.calib.poses import calibration_from_poses
from engine.geometry.homography import apply_homography
from engine.sweep.stack import read_stack
from engine.tiffio import read_tiff_info

FOV = 50.815436217896945


def _sac(*args):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *map(str, args)],
                          capture_output=True, text=True)


def test_sac_refocus_matches_an_exact_per_depth_warp_on_the_forest(shared_data, tmp_path, bench_module):
    bench = bench_module("bench_aos_refocus")
    bench.DATA = forest = shared_data / "aos-f0-forest"
    done = _sac("refocus", "--poses", forest / "poses" / "poses_first30.json", "--images",
                forest / "images_ldr", "--fov-deg", FOV, "--depths", "0:12000:12000",
                "--out", tmp_path, "--quiet")
    assert done.returncode == 0, done.stderr
    sac = read_stack(tmp_path / "stack-sap.tif")
    report = json.loads((tmp_path / "refocus.json").read_text())
    assert report["depths_mm"] == [0.0, 12000.0]
    info = read_tiff_info(tmp_path / "stack-sap.tif")  # Fiji/napari open it at physical scale
    assert info.axes == "ZYX" and info.z_spacing_mm == 12000.0 and info.z_origin_mm == 0.0
    assert info.pixel_mm == pytest.approx(report["ref_px_mm"], rel=1e-6)
    made_by = json.loads((tmp_path / "made-by.json").read_text())
    assert made_by["made_by"]["command"].startswith("sac refocus")
    assert made_by["files"]["stack-sap.tif"]["pixel_mm"] == pytest.approx(report["ref_px_mm"], rel=1e-6)
    # the views' heights spread 26..58 m: no common aperture plane
    assert max(report["view_heights_mm"]) - min(report["view_heights_mm"]) > 30000
    poses = [p.with_intrinsics(intrinsics_from_fov((512, 512), FOV), (512, 512))
             for p in read_aos_poses(forest / "poses" / "poses_first30.json")]
    plane = reference_plane(poses, point=np.zeros(3), normal=[0.0, 0.0, 1.0])
    exact, _ = bench.independent_stack(report["depths_mm"], plane)
    for j in range(2):
        mask = np.isfinite(sac[j]) & np.isfinite(exact[j])
        assert mask.mean() > 0.9
        figures = bench.compare(sac[j], exact[j], mask)
        assert figures["ncc"] >= 0.999
        assert figures["offset_px"] <= 0.1
        assert abs(figures["laplacian_ratio"] - 1.0) <= 0.05


def _write_colmap(folder: Path, poses, size_rc):
    folder.mkdir()
    rows, cols = size_rc
    K = poses[0].K
    (folder / "cameras.txt").write_text(
        f"# Camera list\n1 PINHOLE {cols} {rows} {float(K[0, 0])!r} {float(K[1, 1])!r} {float(K[0, 2])!r} {float(K[1, 2])!r}\n")
    lines = ["# Image list"]
    for i, p in enumerate(poses):
        q = _quaternion(p.R)
        lines += [f"{i + 1} {' '.join(repr(float(v)) for v in q)} {' '.join(repr(float(v)) for v in p.t)} 1 {p.name}", ""]
    (folder / "images.txt").write_text("\n".join(lines) + "\n")


def _quaternion(R):
    w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w)])


def test_colmap_model_gives_each_view_the_exact_homography_of_the_plane(shared_data, tmp_path):
    forest = shared_data / "aos-f0-forest"
    poses = [p.with_intrinsics(intrinsics_from_fov((512, 512), FOV), (512, 512))
             for p in read_aos_poses(forest / "poses" / "poses_first30.json")][:6]
    _write_colmap(tmp_path / "sparse", poses, (512, 512))
    back = read_colmap_poses(tmp_path / "sparse")
    assert [p.name for p in back] == [p.name for p in poses]
    for a, b in zip(back, poses):
        np.testing.assert_allclose(a.R, b.R, atol=1e-6)
        np.testing.assert_allclose(a.center, b.center, atol=1e-5)
    plane = reference_plane(back, point=np.zeros(3), normal=[0, 0, 1.0], ref_shape_rc=(64, 80))
    cal = calibration_from_poses(back, plane, units_mm=1000.0)
    pts = np.array([[0.0, 0.0], [79.0, 10.0], [40.0, 63.0]])
    world = plane.origin + pts[:, :1] * plane.px * plane.col_axis + pts[:, 1:] * plane.px * plane.row_axis
    for dev, pose in zip(cal.cameras, back):
        seen = (world @ pose.R.T + pose.t) @ pose.K.T
        np.testing.assert_allclose(apply_homography(dev.frame_from_ref, pts), seen[:, :2] / seen[:, 2:],
                                   atol=1e-6)
        assert abs(dev.height_mm - 1000.0 * (pose.center @ plane.normal)) < 1e-6


def _tiny_aos(folder: Path, *, count=3, size=(40, 40), bad=None):
    (folder / "images").mkdir(parents=True)
    images = []
    for i in range(count):
        M = [[1, 0, 0, 0.1 * i], [0, 1, 0, 0], [0, 0, 1, 20.0]]
        if bad == "nan" and i == 1:
            M[2][3] = "nan"
        images.append({"imagefile": f"v{i}.tiff", "M3x4": M})
        shape = (size[0] + 2, size[1]) if bad == "size" and i == 2 else size
        if not (bad == "missing" and i == 2):
            cv2.imwrite(str(folder / "images" / f"v{i}.png"), np.full(shape, 100 + i, np.uint8))
    (folder / "poses.json").write_text(json.dumps({"images": images}))
    return folder / "poses.json", folder / "images"


@pytest.mark.parametrize("bad, message", [
    ("missing", "1 of the 3 posed views have no image"),
    ("nan", "non-finite number"),
    ("size", "every view must have the same size"),
    ("tilt", "tilt"),
])
def test_bad_pose_input_is_one_line(tmp_path, bad, message):
    poses, images = _tiny_aos(tmp_path, bad=bad)
    extra = ["--tilt", "85,0"] if bad == "tilt" else []
    done = _sac("refocus", "--poses", poses, "--images", images, "--fov-deg", 40, "--depths", 0,
                "--out", tmp_path / "out", "--quiet", *extra)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_refocus_without_a_field_of_view_for_aos_poses_is_refused(tmp_path):
    poses, images = _tiny_aos(tmp_path)
    done = _sac("refocus", "--poses", poses, "--images", images, "--depths", 0, "--out", tmp_path / "o")
    assert done.returncode == 2 and "--fov-deg" in done.stderr

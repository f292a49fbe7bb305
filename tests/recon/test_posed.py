"""Camera arrays and drones: poses -> Calibration -> ``sac refocus``, on the real AOS F0 views.

The independent model (``bench/bench_aos_refocus.py``) projects every reference pixel's point
of the focal plane with each view's own pose, per pixel; ``sac refocus`` must agree with it
and be as sharp (one resampling).
"""

import json
import struct
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from engine.calib.pose_core import CameraPose, fov_intrinsics as intrinsics_from_fov
from engine.calib.pose_formats import read_colmap_points
from engine.calib.poses import calibration_from_poses, read_aos_poses, read_colmap_poses, read_poses, reference_plane
from engine.recon.posed import view_with_intrinsics, posed_calibration, refocus_stack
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
        # COLMAP counts from the image corner: the first pixel's centre is 0.5
        f"# Camera list\n1 PINHOLE {cols} {rows} {float(K[0, 0])!r} {float(K[1, 1])!r} {float(K[0, 2] + 0.5)!r} {float(K[1, 2] + 0.5)!r}\n")
    lines = ["# Image list"]
    for i, p in enumerate(poses):
        q = _quaternion(p.R)
        lines += [f"{i + 1} {' '.join(repr(float(v)) for v in q)} {' '.join(repr(float(v)) for v in p.t)} 1 {p.name}", ""]
    (folder / "images.txt").write_text("\n".join(lines) + "\n")


def _quaternion(R):
    w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w)])


def _forest_poses(shared_data, count=6):
    """The first AOS views, their rotations made orthonormal to double precision (the file's
    are to ~1e-7), so that every format can reproduce them exactly."""
    forest = shared_data / "aos-f0-forest"
    out = []
    for p in read_aos_poses(forest / "poses" / "poses_first30.json")[:count]:
        U, _, Vt = np.linalg.svd(p.R)
        R = U @ Vt
        out.append(CameraPose(p.name, intrinsics_from_fov((512, 512), FOV), R, -R @ p.center, (512, 512)))
    return out


def _assert_same_views(back, poses):
    """The poses read back are the AOS ones, and each view's plane homography is exact: every
    reference pixel lands where the original pose projects its world point, to 1e-6 px."""
    assert [Path(p.name).stem for p in back] == [Path(p.name).stem for p in poses]
    for a, b in zip(back, poses):
        np.testing.assert_allclose(a.R, b.R, atol=1e-6)
        np.testing.assert_allclose(a.center, b.center, atol=1e-5)
    plane = reference_plane(back, point=np.zeros(3), normal=[0, 0, 1.0], ref_shape_rc=(64, 80))
    cal = calibration_from_poses(back, plane, units_mm=1000.0)
    pts = np.array([[0.0, 0.0], [79.0, 10.0], [40.0, 63.0]])
    world = plane.origin + pts[:, :1] * plane.px * plane.col_axis + pts[:, 1:] * plane.px * plane.row_axis
    for dev, read, pose in zip(cal.cameras, back, poses):
        seen = (world @ pose.R.T + pose.t) @ pose.K.T
        # exact by construction: the homography is the pose's projection of the plane (float64 rounding)
        np.testing.assert_allclose(apply_homography(dev.frame_from_ref, pts), seen[:, :2] / seen[:, 2:],
                                   atol=1e-6)
        # exact by construction: float64 rounding only
        assert abs(dev.height_mm - 1000.0 * (read.center @ plane.normal)) < 1e-6


def test_colmap_model_gives_each_view_the_exact_homography_of_the_plane(shared_data, tmp_path):
    poses = _forest_poses(shared_data)
    _write_colmap(tmp_path / "sparse", poses, (512, 512))
    _assert_same_views(read_colmap_poses(tmp_path / "sparse"), poses)


def _write_colmap_binary(folder: Path, poses, size_rc, *, points=()):
    """COLMAP's binary model (engine.calib.pose_formats documents the layout)."""
    folder.mkdir()
    rows, cols = size_rc
    K = poses[0].K
    (folder / "cameras.bin").write_bytes(struct.pack("<QiiQQdddd", 1, 1, 1, cols, rows, K[0, 0], K[1, 1],
                                                     K[0, 2] + 0.5, K[1, 2] + 0.5))
    data = struct.pack("<Q", len(poses))
    for i, p in enumerate(poses):
        data += struct.pack("<idddddddi", i + 1, *_quaternion(p.R), *p.t, 1) + p.name.encode() + b"\0"
        data += struct.pack("<Q", 2) + struct.pack("<ddq", 1.0, 2.0, -1) * 2  # two 2-D points
    (folder / "images.bin").write_bytes(data)
    data = struct.pack("<Q", len(points))
    for j, xyz in enumerate(points):
        data += struct.pack("<QdddBBBdQ", j, *xyz, 1, 2, 3, 0.5, 1) + struct.pack("<ii", 1, 0)
    (folder / "points3D.bin").write_bytes(data)


def test_colmap_binary_model_gives_each_view_the_exact_homography(shared_data, tmp_path):
    poses = _forest_poses(shared_data)
    _write_colmap_binary(tmp_path / "sparse", poses, (512, 512), points=[(0, 0, 0), (1, 1, 0.5), (2, 0, 1.0)])
    (tmp_path / "sparse" / "images.txt").write_text("not read: COLMAP prefers the binary model\n")
    back, fmt = read_poses(tmp_path / "sparse")
    assert fmt == "colmap"
    _assert_same_views(back, poses)
    np.testing.assert_array_equal(read_colmap_points(tmp_path / "sparse")[1], [1, 1, 0.5])


def _write_transforms(path: Path, poses, size_rc, *, angle_only=False):
    """instant-ngp / nerfstudio transforms.json: camera -> world 4x4 in OpenGL's axes."""
    rows, cols = size_rc
    K = poses[0].K
    frames = []
    for p in poses:
        M = np.eye(4)
        M[:3, :3] = p.R.T @ np.diag([1.0, -1.0, -1.0])
        M[:3, 3] = p.center
        frames.append({"file_path": f"images/{Path(p.name).stem}", "transform_matrix": M.tolist()})
    top = ({"camera_angle_x": 2 * np.arctan(cols / 2 / K[0, 0])} if angle_only else
           {"fl_x": K[0, 0], "fl_y": K[1, 1], "cx": K[0, 2] + 0.5, "cy": K[1, 2] + 0.5, "w": cols, "h": rows})
    path.write_text(json.dumps({**top, "frames": frames}))


@pytest.mark.parametrize("angle_only", [False, True])
def test_transforms_json_gives_each_view_the_exact_homography(shared_data, tmp_path, angle_only):
    poses = _forest_poses(shared_data)
    _write_transforms(tmp_path / "transforms.json", poses, (512, 512), angle_only=angle_only)
    back, fmt = read_poses(tmp_path / "transforms.json")
    assert fmt == "transforms"
    back = [view_with_intrinsics(p, (512, 512), None, fmt="transforms") for p in back]  # the field needs the image size
    _assert_same_views(back, poses)


def _tiny_aos(folder: Path, *, count=3, size=(40, 40), bad=None, fmt="aos"):
    """Three views 20 m above the ground (AOS JSON, transforms.json or a COLMAP binary model)."""
    (folder / "images").mkdir(parents=True)
    images, frames = [], []
    for i in range(count):
        M = [[1, 0, 0, 0.1 * i], [0, 1, 0, 0], [0, 0, 1, 20.0]]
        if bad == "nan" and i == 1:
            M[2][3] = "nan"
        images.append({"imagefile": f"v{i}.tiff", "M3x4": M})
        # the same camera -> world in OpenGL's axes: R = I, centre -t
        frames.append({"file_path": f"v{i}", "transform_matrix": [
            [1, 0, 0, -0.1 * i], [0, -1, 0, 0], [0, 0, -1, "nan" if bad == "nan" and i == 1 else -20.0],
            [0, 0, 0, 1]]})
        shape = (size[0] + 2, size[1]) if bad == "size" and i == 2 else size
        if not (bad == "missing" and i == 2):
            cv2.imwrite(str(folder / "images" / f"v{i}.png"), np.full(shape, 100 + i, np.uint8))
    if fmt == "transforms":
        (folder / "transforms.json").write_text(json.dumps({"camera_angle_x": 0.7, "frames": frames}))
        return folder / "transforms.json", folder / "images"
    if fmt == "colmap-bin":
        poses = [CameraPose(f"v{i}.png", intrinsics_from_fov(size, 40.0), np.eye(3), np.array([0.1 * i, 0, 20.0]),
                            size) for i in range(count)]
        _write_colmap_binary(folder / "sparse", poses, size)
        if bad == "truncated":
            data = (folder / "sparse" / "images.bin").read_bytes()
            (folder / "sparse" / "images.bin").write_bytes(data[:-30])
        return folder / "sparse", folder / "images"
    (folder / "poses.json").write_text(json.dumps({"images": images}))
    return folder / "poses.json", folder / "images"


@pytest.mark.parametrize("fmt, bad, message", [
    ("aos", "missing", "1 of the 3 posed views have no image"),
    ("aos", "nan", "non-finite number"),
    ("aos", "size", "every view must have the same size"),
    ("aos", "tilt", "tilt"),
    ("transforms", "nan", "non-finite number"),
    ("transforms", "distance", "give --plane-distance"),
    ("colmap-bin", "truncated", "truncated"),
])
def test_bad_pose_input_is_one_line(tmp_path, fmt, bad, message):
    poses, images = _tiny_aos(tmp_path, bad=bad, fmt=fmt)
    extra = ["--tilt", "85,0"] if bad == "tilt" else []
    if fmt != "aos" and bad != "distance":
        extra += ["--plane-distance", 20]
    done = _sac("refocus", "--poses", poses, "--images", images, "--fov-deg", 40, "--depths", 0,
                "--out", tmp_path / "out", "--quiet", *extra)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_transforms_json_refocuses_like_the_aos_poses(tmp_path):
    """The same three views as transforms.json (field from camera_angle_x) and as AOS JSON give
    the same SAP image (missing images and mismatched sizes take the same path as the AOS
    poses' above)."""
    outs = []
    for fmt in ("aos", "transforms"):
        poses, images = _tiny_aos(tmp_path / fmt, fmt=fmt)
        cal, frames = posed_calibration(poses, images, plane_distance=20.0,
                                        fov_deg=float(np.degrees(0.7)) if fmt == "aos" else None)
        outs.append(refocus_stack(frames, cal, [0.0]))
    np.testing.assert_allclose(outs[1], outs[0], atol=1e-4, equal_nan=True)


def test_refocus_without_a_field_of_view_for_aos_poses_is_refused(tmp_path):
    poses, images = _tiny_aos(tmp_path)
    done = _sac("refocus", "--poses", poses, "--images", images, "--depths", 0, "--out", tmp_path / "o")
    assert done.returncode == 2 and "--fov-deg" in done.stderr

"""Each pose format's pixel convention, against an independent warp written from its own docs.

Real AOS F0 views (cropped to 480 x 512 so that rows and columns cannot be swapped unseen) get
an off-centre principal point and are written as each format (COLMAP text and binary,
transforms.json with ``fl_x fl_y cx cy`` or only ``camera_angle_x``, AOS with a field of view).
``sac``'s reader and refocus (``posed_calibration`` + ``refocus_stack``) must equal a warp that
follows the format's documentation and nothing of sac's:

- COLMAP (doc/database.rst): "the upper left image corner has coordinate (0, 0) and the center
  of the upper left most pixel has coordinate (0.5, 0.5)"; ``x = fx X/Z + cx`` in camera
  coordinates ``R X + t`` (cameras.rst: PINHOLE ``fx, fy, cx, cy``);
- transforms.json (nerfstudio, quickstart/data_conventions): OpenGL camera -> world matrices
  (x right, y up, looking along -z), ``Cameras.get_image_coords(pixel_offset=0.5)``: pixel ``i``
  at ``i + 0.5``; ``camera_angle_x`` gives ``focal = 0.5 w / tan(0.5 camera_angle_x)`` about
  the image centre ``w / 2``;
- AOS (LFR/src/AOS.cpp): ``glm::perspective(glm::radians(fov), ...)``, a symmetric frustum whose
  angle is the vertical field, onto a texture with texel centres at ``(i + 0.5) / size``.

The doc's coordinate of a pixel centre is array index + 0.5; the independent warp samples with
``cv2.remap`` (array coordinates) at ``doc - 0.5``. Printed per format: the largest difference
of the sampling positions (px), the registration offset of the SAP images (px, least squares on
the gradients) and, for scale, the offset the old convention (principal point taken as an array
coordinate) gives.

    PYTHONPATH=. python bench/bench_pixel_convention.py
"""

from __future__ import annotations

import json
import os
import struct
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
DATA = SHARED_DATA / "aos-f0-forest"
SIZE_RC = (480, 512)
# an off-centre principal point (doc convention: from the corner) and unequal focal lengths
FX, FY, CX, CY = 520.0, 505.0, 300.3, 190.7
ANGLE_X = 0.9  # rad, for camera_angle_x (centred)
AOS_FOV_DEG = 50.815436217896945
FORMATS = ("colmap-text", "colmap-binary", "transforms", "transforms-angle", "aos")
DEPTHS_MM = (0.0, 6000.0)
GL_TO_CV = np.diag([1.0, -1.0, -1.0])


def forest_views(count: int = 5):
    """[(name, R world->camera, centre)], images {name: (rows, cols) uint8} of the first views
    (rotations made orthonormal to double precision so every format can hold them exactly)."""
    data = json.loads((DATA / "poses" / "poses_first30.json").read_text())["images"][:count]
    views, images = [], {}
    for entry in data:
        M = np.array([[float(v) for v in row] for row in entry["M3x4"]])
        U, _, Vt = np.linalg.svd(M[:, :3])
        R = U @ Vt
        centre = -M[:, :3].T @ M[:, 3]
        name = Path(entry["imagefile"]).stem + ".png"
        image = cv2.imread(str(DATA / "images_ldr" / name), cv2.IMREAD_GRAYSCALE)
        images[name] = np.ascontiguousarray(image[:SIZE_RC[0], :SIZE_RC[1]])
        views.append((name, R, centre))
    return views, images


def _quaternion(R):
    w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                     (R[1, 0] - R[0, 1]) / (4 * w)])


def write_format(fmt: str, folder: Path, views, images) -> Path:
    """The views as ``fmt`` in ``folder`` (images in ``folder/images``); returns the pose path."""
    rows, cols = SIZE_RC
    (folder / "images").mkdir(parents=True)
    for name, image in images.items():
        cv2.imwrite(str(folder / "images" / name), image)
    if fmt == "colmap-text":
        sparse = folder / "sparse"
        sparse.mkdir()
        (sparse / "cameras.txt").write_text(f"# Number of cameras: 1\n1 PINHOLE {cols} {rows} {FX!r} {FY!r} {CX!r} {CY!r}\n")
        lines = [f"# Number of images: {len(views)}, mean observations per image: 0"]
        for i, (name, R, c) in enumerate(views):
            t = -R @ c
            lines += [f"{i + 1} {' '.join(repr(float(v)) for v in _quaternion(R))} "
                      f"{' '.join(repr(float(v)) for v in t)} 1 {name}", ""]
        (sparse / "images.txt").write_text("\n".join(lines) + "\n")
        return sparse
    if fmt == "colmap-binary":
        sparse = folder / "sparse"
        sparse.mkdir()
        (sparse / "cameras.bin").write_bytes(struct.pack("<QiiQQdddd", 1, 1, 1, cols, rows, FX, FY, CX, CY))
        data = struct.pack("<Q", len(views))
        for i, (name, R, c) in enumerate(views):
            data += struct.pack("<idddddddi", i + 1, *_quaternion(R), *(-R @ c), 1) + name.encode() + b"\0"
            data += struct.pack("<Q", 0)
        (sparse / "images.bin").write_bytes(data)
        return sparse
    if fmt in ("transforms", "transforms-angle"):
        frames = []
        for name, R, c in views:
            M = np.eye(4)
            M[:3, :3] = R.T @ GL_TO_CV
            M[:3, 3] = c
            frames.append({"file_path": f"images/{name}", "transform_matrix": M.tolist()})
        top = ({"camera_angle_x": ANGLE_X} if fmt == "transforms-angle" else
               {"fl_x": FX, "fl_y": FY, "cx": CX, "cy": CY, "w": cols, "h": rows})
        path = folder / "transforms.json"
        path.write_text(json.dumps({**top, "frames": frames}))
        return path
    images_json = [{"imagefile": name, "M3x4": np.column_stack([R, -R @ c]).tolist()} for name, R, c in views]
    path = folder / "poses.json"
    path.write_text(json.dumps({"images": images_json}))
    return path


def images_dir(fmt: str, folder: Path) -> Path:
    # transforms.json names its images relative to its own folder
    return folder if fmt.startswith("transforms") else folder / "images"


def doc_pixels(fmt: str, R, centre, world: np.ndarray) -> np.ndarray:
    """(..., 2) the format's documented image coordinates (from the corner) of world points."""
    rows, cols = SIZE_RC
    if fmt.startswith("colmap"):
        cam = (world - centre) @ R.T  # R X + t with t = -R c
        return np.stack([FX * cam[..., 0] / cam[..., 2] + CX, FY * cam[..., 1] / cam[..., 2] + CY], -1)
    if fmt.startswith("transforms"):
        c2w = np.eye(4)
        c2w[:3, :3] = R.T @ GL_TO_CV
        c2w[:3, 3] = centre
        gl = (world - centre) @ c2w[:3, :3]  # camera (OpenGL axes) coordinates
        if fmt == "transforms":
            fx, fy, cx, cy = FX, FY, CX, CY
        else:
            fx = fy = 0.5 * cols / np.tan(0.5 * ANGLE_X)
            cx, cy = cols / 2.0, rows / 2.0
        depth = -gl[..., 2]  # looking along -z
        return np.stack([fx * gl[..., 0] / depth + cx, -fy * gl[..., 1] / depth + cy], -1)
    f = 0.5 * rows / np.tan(0.5 * np.radians(AOS_FOV_DEG))  # glm::perspective's fovy
    cam = (world - centre) @ R.T
    return np.stack([f * cam[..., 0] / cam[..., 2] + cols / 2.0, f * cam[..., 1] / cam[..., 2] + rows / 2.0], -1)


def plane_points(centres: np.ndarray, plane, depth_mm: float, units_mm: float) -> np.ndarray:
    """(rows, cols, 3) world points of the focal plane ``depth_mm`` in front of the reference
    plane (parallel to it), each where the reference viewpoint (the mean of the view centres)
    sees it through the reference pixel: what a refocused reference pixel means."""
    rows, cols = plane.shape_rc
    cc, rr = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    ground = plane.origin + cc[..., None] * plane.px * plane.col_axis + rr[..., None] * plane.px * plane.row_axis
    c_ref = np.mean(centres, axis=0)
    h = (c_ref - plane.origin) @ plane.normal
    t = (h - depth_mm / units_mm) / h
    return c_ref + t * (ground - c_ref)


def independent_sap(fmt: str, views, images, world: np.ndarray, *, convention_px: float = 0.5):
    """Mean of the views sampled by ``cv2.remap`` at the documented coordinates minus
    ``convention_px`` (0.5: the docs' pixel centres; 0: the old, wrong reading)."""
    rows, cols = SIZE_RC
    total = np.zeros(world.shape[:2]); count = np.zeros(world.shape[:2])
    positions = []
    for name, R, centre in views:
        xy = doc_pixels(fmt, R, centre, world) - convention_px
        positions.append(xy)
        u, v = xy[..., 0].astype(np.float32), xy[..., 1].astype(np.float32)
        ok = (u >= 0) & (u <= cols - 1) & (v >= 0) & (v <= rows - 1)
        sample = cv2.remap(images[name].astype(np.float32), u, v, cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)
        total += np.where(ok, sample, 0)
        count += ok
    return np.where(count > 0, total / np.maximum(count, 1), np.nan), positions


def registration_offset_px(a: np.ndarray, b: np.ndarray) -> float:
    """|d| of the least-squares shift with a(x) = b(x + d) over the pixels both hold (one
    Gauss-Newton step on b's gradients: exact to first order for the sub-pixel shifts here)."""
    mask = np.isfinite(a) & np.isfinite(b)
    mask = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    fb = np.where(np.isfinite(b), b, 0).astype(np.float64)
    gy, gx = np.gradient(fb)
    g = np.stack([gx[mask], gy[mask]], 1)
    diff = (np.where(mask, a, 0) - fb)[mask]
    d = np.linalg.lstsq(g, diff, rcond=None)[0]
    return float(np.hypot(*d))


def measure(fmt: str, folder: Path, views, images) -> dict:
    """Largest sampling-position difference and SAP registration offsets for one format."""
    sys.path.insert(0, str(ROOT))
    from engine.geometry.homography import apply_homography
    from engine.recon.posed import posed_calibration, refocus_stack
    from engine.calib.poses import reference_plane

    poses_path = write_format(fmt, folder, views, images)
    kwargs = {"fov_deg": AOS_FOV_DEG} if fmt == "aos" else {"plane_distance": 26.0}
    calibration, frames = posed_calibration(poses_path, images_dir(fmt, folder), **kwargs)
    sac = refocus_stack(frames, calibration, DEPTHS_MM)
    # sac's own reference grid (a grid is no format's convention); the rest is the docs'
    from engine.calib.poses import read_poses
    from engine.recon.posed import reference_point, view_with_intrinsics
    poses, _ = read_poses(poses_path)
    poses = [view_with_intrinsics(p, SIZE_RC, kwargs.get("fov_deg"), fmt="aos" if fmt == "aos" else "x") for p in poses]
    point, normal, _ = reference_point("aos" if fmt == "aos" else "transforms", poses, poses_path,
                                        kwargs.get("plane_distance"))
    plane = reference_plane(poses, point=point, normal=normal)
    figures = {"position_px": 0.0, "offset_px": [], "old_offset_px": []}
    rows, cols = plane.shape_rc
    cc, rr = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    for j, depth in enumerate(DEPTHS_MM):
        world = plane_points(np.array([c for _, _, c in views]), plane, depth, 1000.0)
        exact, positions = independent_sap(fmt, views, images, world)
        old, _ = independent_sap(fmt, views, images, world, convention_px=0.0)
        at = calibration.at_depth(depth)
        for cam, xy in zip(at.cameras, positions):
            mapped = apply_homography(cam.frame_from_ref, np.stack([cc, rr], -1))
            seen = np.isfinite(sac[j])
            figures["position_px"] = max(figures["position_px"], float(np.abs(mapped - xy)[seen].max()))
        figures["offset_px"].append(registration_offset_px(sac[j], exact))
        figures["old_offset_px"].append(registration_offset_px(sac[j], old))
    return figures


def main() -> None:
    import tempfile

    views, images = forest_views()
    from timing import cpu_model  # bench/timing.py (a sibling: python bench/x.py puts bench/ on the path)

    print(f"pose formats vs independent warps from their docs: {len(views)} AOS F0 views cropped "
          f"to {SIZE_RC[0]}x{SIZE_RC[1]}, principal point ({CX}, {CY}), depths {DEPTHS_MM} mm; "
          f"CPU {cpu_model()}")
    print(f"{'format':>17} | max position diff px | SAP offset px per depth | old convention offset px")
    for fmt in FORMATS:
        with tempfile.TemporaryDirectory() as tmp:
            f = measure(fmt, Path(tmp), views, images)
        print(f"{fmt:>17} | {f['position_px']:20.2e} | {' '.join(f'{v:.1e}' for v in f['offset_px']):>23} | "
              f"{' '.join(f'{v:.3f}' for v in f['old_offset_px'])}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()

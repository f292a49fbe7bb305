"""The fuzzer over the pose loaders (issue 21.7): AOS JSON, transforms.json, COLMAP text and
COLMAP binary, each read as ``sac refocus`` reads it (``posed_calibration``: poses, image names
confined to their folder, intrinsics, reference plane, memory plan, views). Every case is
accepted and valid (finite geometry, every view inside the limits) or refused with one
``SacError`` line; never another exception, a hang, or a file written."""

from __future__ import annotations

import json
import os
import struct

import cv2
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fuzz.harness import FUZZ, run_case
from fuzz.mutate import HOSTILE_VALUES, file_bytes

SIZE = (40, 40)
VIEWS = [(np.eye(3), np.array([0.1 * i, 0.0, 20.0])) for i in range(3)]  # world -> camera, 20 m up
AOS = {"images": [{"imagefile": f"v{i}.tiff", "M3x4": [[1, 0, 0, f"{0.1 * i}"], [0, 1, 0, 0], [0, 0, 1, 20.0]]}
                  for i in range(3)]}
TRANSFORMS = {"fl_x": 40.0, "fl_y": 40.0, "cx": 20.0, "cy": 20.0, "w": 40, "h": 40, "frames": [
    {"file_path": f"images/v{i}.png",
     "transform_matrix": [[1, 0, 0, -0.1 * i], [0, -1, 0, 0], [0, 0, -1, -20.0], [0, 0, 0, 1]]} for i in range(3)]}
CAMERAS_TXT = "# Number of cameras: 1\n1 PINHOLE 40 40 40.0 40.0 20.0 20.0\n"
IMAGES_TXT = "# Number of images: 3, mean observations per image: 1\n" + "".join(
    f"{i + 1} 1 0 0 0 {0.1 * i} 0 20 1 v{i}.png\n10.0 12.0 -1\n" for i in range(3))


def _images(folder):
    (folder / "images").mkdir(parents=True)
    for i in range(3):
        cv2.imwrite(str(folder / "images" / f"v{i}.png"), np.full(SIZE, 90 + 10 * i, np.uint8))
    return folder / "images"


def _valid(result):
    calibration, frames = result
    # the reader's limits (engine/storage), by construction: not a measured figure
    assert frames.ndim == 3 and 1 <= frames.shape[0] <= 4096 and frames.shape[1:] == SIZE
    assert np.isfinite(calibration.ref_px_mm) and calibration.ref_px_mm > 0
    assert np.isfinite(calibration.focal_distance_mm)
    for device in calibration.cameras:
        assert np.all(np.isfinite(device.frame_from_ref)) and np.isfinite(device.height_mm)
        assert device.height_mm > 0


def _load(folder, poses, images, **kwargs):
    from engine.recon.posed import posed_calibration

    before = sorted(os.listdir(folder))
    result = run_case(kwargs.pop("loader"), lambda: posed_calibration(poses, images, **kwargs), _valid)
    assert sorted(os.listdir(folder)) == before  # a loader writes nothing
    return result


@FUZZ
@given(raw=file_bytes(AOS))
def test_aos_pose_files(tmp_path_factory, raw):
    folder = tmp_path_factory.mktemp("aos")
    images = _images(folder)
    (folder / "poses.json").write_bytes(raw)
    _load(folder, folder / "poses.json", images, fov_deg=40.0, loader="AOS poses")


@FUZZ
@given(raw=file_bytes(TRANSFORMS))
def test_transforms_json_files(tmp_path_factory, raw):
    folder = tmp_path_factory.mktemp("transforms")
    _images(folder)
    (folder / "transforms.json").write_bytes(raw)
    _load(folder, folder / "transforms.json", folder, plane_distance=20.0, loader="transforms.json")


TOKENS = [repr(v) if isinstance(v, float) else str(v) for v in HOSTILE_VALUES
          if not isinstance(v, (list, dict))] + ["SIMPLE_RADIAL", "OPENCV", "PINHOLE", "#", "../x.png",
                                                 "/etc/passwd", "1e300", "-1e300", "nan"]


@st.composite
def colmap_text(draw, text: str) -> str:
    """``text`` with 1..3 damages: a token replaced, a line dropped or doubled, cut short."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["token", "token", "token", "drop", "double", "cut", "header"]))
        if not lines:
            break
        at = draw(st.integers(0, len(lines) - 1))
        if op == "token":
            parts = lines[at].split(" ")
            parts[draw(st.integers(0, len(parts) - 1))] = draw(st.sampled_from(TOKENS) | st.text(max_size=4))
            lines[at] = " ".join(parts)
        elif op == "drop":
            del lines[at]
        elif op == "double":
            lines.insert(at, lines[at])
        elif op == "cut":
            lines = lines[:at]
        else:
            lines[0] = lines[0].replace("3", draw(st.sampled_from(["0", "4", "99999999999999999999", "-1"])))
    return "\n".join(lines) + ("\n" if draw(st.booleans()) else "")


@FUZZ
@given(cameras=st.one_of(st.just(CAMERAS_TXT), colmap_text(CAMERAS_TXT)),
       images_txt=st.one_of(st.just(IMAGES_TXT), colmap_text(IMAGES_TXT), colmap_text(IMAGES_TXT)),
       encoding=st.sampled_from(["utf-8"] * 5 + ["latin-1-bytes"]))
def test_colmap_text_models(tmp_path_factory, cameras, images_txt, encoding):
    folder = tmp_path_factory.mktemp("colmap")
    images = _images(folder)
    sparse = folder / "sparse"
    sparse.mkdir()
    (sparse / "cameras.txt").write_text(cameras, encoding="utf-8", errors="surrogatepass")
    data = images_txt.encode("utf-8", errors="surrogatepass")
    (sparse / "images.txt").write_bytes(data + (b"\xff\xfe" if encoding != "utf-8" else b""))
    _load(folder, sparse, images, plane_distance=20.0, loader="COLMAP text")


def _colmap_binary() -> tuple[bytes, bytes]:
    cameras = struct.pack("<QiiQQdddd", 1, 1, 1, SIZE[1], SIZE[0], 40.0, 40.0, 20.0, 20.0)
    images = struct.pack("<Q", len(VIEWS))
    for i, (R, t) in enumerate(VIEWS):
        images += struct.pack("<idddddddi", i + 1, 1.0, 0.0, 0.0, 0.0, *t, 1) + f"v{i}.png".encode() + b"\0"
        images += struct.pack("<Q", 1) + struct.pack("<ddq", 10.0, 12.0, -1)
    return cameras, images


FIELD_VALUES = [struct.pack("<d", v) for v in (float("nan"), float("inf"), 1e300, -1e300, 0.0, -1.0, 1e-300)] + \
    [struct.pack("<Q", v) for v in (0, 2**63, 2**64 - 1, 4097, 100000)] + [struct.pack("<i", v) for v in (-1, 7, 2**31 - 1)]


@st.composite
def damaged_bytes(draw, raw: bytes) -> bytes:
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["field", "field", "byte", "cut", "extend"]))
        at = draw(st.integers(0, max(len(raw) - 1, 0)))
        if op == "field":
            value = draw(st.sampled_from(FIELD_VALUES))
            raw = raw[:at] + value + raw[at + len(value):]
        elif op == "byte":
            raw = raw[:at] + bytes([draw(st.integers(0, 255))]) + raw[at + 1:]
        elif op == "cut":
            raw = raw[:at]
        else:
            raw = raw + draw(st.binary(max_size=16))
    return raw


CAMERAS_BIN, IMAGES_BIN = _colmap_binary()


@FUZZ
@given(cameras=st.one_of(st.just(CAMERAS_BIN), damaged_bytes(CAMERAS_BIN)),
       images_bin=st.one_of(damaged_bytes(IMAGES_BIN), damaged_bytes(IMAGES_BIN), st.just(IMAGES_BIN)))
def test_colmap_binary_models(tmp_path_factory, cameras, images_bin):
    folder = tmp_path_factory.mktemp("colmapbin")
    images = _images(folder)
    sparse = folder / "sparse"
    sparse.mkdir()
    (sparse / "cameras.bin").write_bytes(cameras)
    (sparse / "images.bin").write_bytes(images_bin)
    _load(folder, sparse, images, plane_distance=20.0, loader="COLMAP binary")


def test_the_unmutated_documents_are_accepted(tmp_path):
    """The fuzzer's bases are valid inputs: the cases it accepts are reached, not assumed."""
    from engine.recon.posed import posed_calibration

    for name, doc, kwargs in (("aos", AOS, {"fov_deg": 40.0}), ("transforms", TRANSFORMS, {"plane_distance": 20.0})):
        folder = tmp_path / name
        _images(folder)
        (folder / "p.json").write_text(json.dumps(doc))
        _valid(posed_calibration(folder / "p.json", folder if name == "transforms" else folder / "images", **kwargs))
    folder = tmp_path / "colmap"
    _images(folder)
    (folder / "sparse").mkdir()
    (folder / "sparse" / "cameras.txt").write_text(CAMERAS_TXT)
    (folder / "sparse" / "images.txt").write_text(IMAGES_TXT)
    _valid(posed_calibration(folder / "sparse", folder / "images", plane_distance=20.0))
    (folder / "sparse" / "cameras.bin").write_bytes(CAMERAS_BIN)
    (folder / "sparse" / "images.bin").write_bytes(IMAGES_BIN)
    _valid(posed_calibration(folder / "sparse", folder / "images", plane_distance=20.0))

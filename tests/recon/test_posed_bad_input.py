"""Bad pose input to ``sac refocus`` (issues 20 and 21): one line naming the field or option,
exit 2, nothing written; never a traceback, never a silent wrong answer (fewer views, an
all-NaN stack), never an allocation the machine cannot hold."""

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from engine.cli.main import main


def _views(folder: Path, count=3, size=(40, 40), *, away=False, name=lambda i: f"v{i}.png"):
    """Views 20 m above the ground looking down at it (``away``: looking up, away from it)."""
    (folder / "images").mkdir(parents=True, exist_ok=True)
    images = []
    for i in range(count):
        M = [[1, 0, 0, 0.1 * i], [0, -1, 0, 0], [0, 0, -1, -20.0]] if away else \
            [[1, 0, 0, 0.1 * i], [0, 1, 0, 0], [0, 0, 1, 20.0]]
        images.append({"imagefile": name(i), "M3x4": M})
        cv2.imwrite(str(folder / "images" / f"v{i}.png"), np.full(size, 100 + i, np.uint8))
    return images


def _aos(folder: Path, **kwargs) -> list:
    images = _views(folder, **kwargs)
    (folder / "poses.json").write_text(json.dumps({"images": images}))
    return ["--poses", folder / "poses.json", "--images", folder / "images", "--fov-deg", 40]


def _transforms(folder: Path, *, count=3, top=None, translation=None) -> list:
    _views(folder, count=min(count, 3))
    frames = [json.dumps({"file_path": f"images/v{i % 3}.png", "transform_matrix": [
        [1, 0, 0, -0.1 * i if translation is None else translation], [0, -1, 0, 0],
        [0, 0, -1, 20.0], [0, 0, 0, 1]]}) for i in range(3)]
    text = json.dumps(top or {"camera_angle_x": 0.7})[:-1] + ', "frames": [' + \
        ", ".join(frames[i % 3] for i in range(count)) + "]}"  # joined text: 100000 frames in ms
    (folder / "transforms.json").write_text(text)
    return ["--poses", folder / "transforms.json", "--images", folder, "--plane-distance", 20]


def _colmap(folder: Path, *, cx=20.0, count=3, declared=None, fx=40.0) -> list:
    _views(folder)
    sparse = folder / "sparse"
    sparse.mkdir()
    (sparse / "cameras.txt").write_text(f"# Number of cameras: 1\n1 PINHOLE 40 40 {fx} {fx} {cx} 20\n")
    lines = [f"# Number of images: {declared or count}, mean observations per image: 0"]
    for i in range(count):
        lines += [f"{i + 1} 1 0 0 0 {0.1 * i} 0 20 1 v{i % 3}.png", ""]
    (sparse / "images.txt").write_text("\n".join(lines) + "\n")
    return ["--poses", sparse, "--images", folder / "images", "--plane-distance", 20]


def _refused(capsys, tmp_path, args, *, names: str):
    out = tmp_path / "out"
    rc = main(["refocus", *map(str, args), "--depths", "0", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert names in err, err
    assert not out.exists()
    return err


CASES = {
    # a principal point off the image (COLMAP counts from the corner: 0..40 is on it)
    "principal point outside": (lambda f: _colmap(f, cx=40.5), "cx=40.5 px lies outside the image"),
    "principal point negative": (lambda f: _transforms(f, top={"fl_x": 40, "cx": -3, "cy": 20, "w": 40, "h": 40}),
                                 "cx=-3 px lies outside the image"),
    "focal plane behind every view": (lambda f: _aos(f, away=True), "lies behind every view"),
    "depth behind every view": (lambda f: _aos(f) + ["--depths", "30000"], "--depths 30000"),
    "tilt of 90 degrees": (lambda f: _aos(f) + ["--tilt", "90,0"], "--tilt"),
    "tilt beyond 90 degrees": (lambda f: _aos(f) + ["--tilt", "0,135"], "--tilt"),
    "focal length 1e300": (lambda f: _transforms(f, top={"fl_x": 1e300, "w": 40, "h": 40}), "fl_x=1e+300"),
    "COLMAP focal length 1e300": (lambda f: _colmap(f, fx=1e300), "cameras.txt line 2: 1e+300 is beyond"),
    "COLMAP focal length 1e8": (lambda f: _colmap(f, fx=1e8), "fx=1e+08 px gives a"),
    "units 1e-300": (lambda f: _aos(f) + ["--units-mm", "1e-300"], "--units-mm"),
    "translation 1e300": (lambda f: _transforms(f, translation=1e300), "beyond +-1e+09"),
    "truncated images.txt": (lambda f: _colmap(f, count=1, declared=4), "header says 4 images, it holds 1"),
    "100000 frames": (lambda f: _transforms(f, count=100_000), "more than the 8.0 MiB a pose file may have"),
    "4097 frames": (lambda f: _transforms(f, count=4097), "must hold 1 to 4096 items, got 4097"),
    "10000 COLMAP views": (lambda f: _colmap(f, count=10_000), "more than 4096 images"),
    "reference grid 16384 x 16384": (lambda f: _aos(f) + ["--ref-shape", "16384,16384"], "--ref-shape"),
    # 3 views x 1000 depths x 100 Mpx: the stack alone is 373 GiB, refused before a view loads
    "a refocus beyond memory": (lambda f: _aos(f) + ["--ref-shape", "10000,10000", "--depths", "0:999:1"],
                                "GiB of memory, but only"),
    "absolute image name": (lambda f: _aos(f, name=lambda i: "/etc/passwd"), "points outside --images"),
    "image name climbing out": (lambda f: _aos(f, name=lambda i: f"../images/v{i}.png"), "points outside --images"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_pose_input_is_refused_in_one_line(capsys, tmp_path, case):
    build, names = CASES[case]
    args = build(tmp_path / "in")
    if "--depths" in args:  # the case's own depth replaces the default
        at = args.index("--depths")
        depth = args[at + 1]
        del args[at:at + 2]
        out = tmp_path / "out"
        rc = main(["refocus", *map(str, args), "--depths", depth, "--out", str(out), "--quiet"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and names in err, err
        assert not out.exists()
        return
    _refused(capsys, tmp_path, args, names=names)


def test_an_image_linked_out_of_its_folder_is_refused(capsys, tmp_path):
    args = _aos(tmp_path / "in")
    secret = tmp_path / "secret.png"
    cv2.imwrite(str(secret), np.full((40, 40), 7, np.uint8))
    os.remove(tmp_path / "in" / "images" / "v1.png")
    os.symlink(secret, tmp_path / "in" / "images" / "v1.png")
    _refused(capsys, tmp_path, args, names="points outside --images")


def test_refocus_memory_is_planned_before_the_images_are_read(monkeypatch, tmp_path):
    """The estimate (frames, stack, working set) is checked against the memory available
    before any view is decoded, and the message gives it."""
    from engine.errors import SacError
    from engine.recon import posed
    from engine.storage import limits

    _aos(tmp_path)
    decoded = []
    real = posed.read_image
    monkeypatch.setattr(posed, "read_image", lambda *a, **k: decoded.append(a) or real(*a, **k))
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 10_000)
    with pytest.raises(SacError, match=r"refocusing 3 views of 40x40 px .* needs about .* KiB of memory"):
        posed.posed_calibration(tmp_path / "poses.json", tmp_path / "images", fov_deg=40.0, depth_count=5)
    assert len(decoded) == 1  # the first view's header gives the size; the rest never load


def test_a_refocus_of_days_is_refused_before_it_starts(capsys, monkeypatch, tmp_path):
    """512 views (one image named 512 times) x 1000 depths x 4 Mpx: about 28 h of warping
    at the planned 20 Mpx/s, refused in one line however much memory there is."""
    from engine.storage import limits

    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 2**40)
    folder = tmp_path / "in"
    _views(folder, count=1)
    views = [{"imagefile": "v0.png", "M3x4": [[1, 0, 0, 0.001 * i], [0, 1, 0, 0], [0, 0, 1, 20.0]]}
             for i in range(512)]
    (folder / "poses.json").write_text(json.dumps({"images": views}))
    args = ["--poses", folder / "poses.json", "--images", folder / "images", "--fov-deg", 40,
            "--ref-shape", "2000,2000"]
    out = tmp_path / "out"
    rc = main(["refocus", *map(str, args), "--depths", "0:999:1", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "would take about 28 h" in err, err
    assert not out.exists()

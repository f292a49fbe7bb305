"""Bring-your-own captures: ``sac plan --calibration`` writes every calibration frame with the
operator's instructions; the simulator fills the folder as other software would; ``sac
calibrate --from`` calibrates offline and equals the live run through the same frames."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest
import tifffile

from engine.bench.calib_plan import FRAMES_DIR, PROJECTOR_DIR, write_calibration_plan


def _fill(folder, manifest, groups, *, seed=0):
    """Show the planned frames of ``groups`` on the simulated bench as other software would
    (the PNG read back, the manifest's exposure), in order; returns {name: capture}."""
    from engine.devices.sim_stations import simulated_stations

    stations = simulated_stations(manifest["rig"], seed=seed)
    base = manifest["camera"]["base_exposure_s"]
    captures = {}
    for group in groups:
        projector, camera = stations(group["surface"], group["depth_mm"])
        for f in group["frames"]:
            frame = cv2.imread(str(folder / PROJECTOR_DIR / f"{f['name']}.png"), cv2.IMREAD_UNCHANGED)
            projector.show(frame[None], frame_id=f["frame_id"])
            camera.exposure_s = f["exposure_factor"] * base
            captures[f["name"]] = camera.capture().image[0]
        camera.exposure_s = base
    return captures


def sac(*argv):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *map(str, argv)],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    folder = tmp_path_factory.mktemp("calib") / "plan"
    # the dry run saves its own captures: the same pixels the simulated bench gives when
    # other software shows the frames (checked on two groups below), without a second pass
    manifest, live = write_calibration_plan(folder, "demo", depths_mm=(40.0,), save_captures=True)
    return folder, manifest, live


def test_the_plan_says_what_to_do_before_each_group(filled):
    folder, manifest, _ = filled
    groups = manifest["groups"]
    assert [(g["surface"], g["depth_mm"]) for g in groups] == [
        ("screen", 0.0), ("board", 0.0), ("screen", 40.0), ("board", 40.0), ("board", 0.0),
        ("screen", 0.0)]
    assert groups[2]["instruction"] == ("Place the diffuse white screen 40 mm in front of the "
                                        "vergence point, parallel to the focal plane.")
    assert sorted({f["exposure_factor"] for f in groups[4]["frames"]}) == [2.0 ** s for s in range(-3, 4)]
    names = [f["name"] for g in groups for f in g["frames"]]
    assert len(names) == manifest["frames"] == len(list((folder / PROJECTOR_DIR).glob("*.png")))
    # what a person with other software needs (issue 23): the board to print at its size (the
    # simulated board: 130 mm of 5 mm squares), how to show the frames, the wait, a checklist
    assert manifest["board"]["squares_rc"] == [26, 26] and manifest["board"]["square_mm"] == 5.0
    svg = (folder / "board.svg").read_text()
    assert 'width="130mm"' in svg and svg.count("<rect ") == 1 + 26 * 26 // 2
    assert "unscaled" in manifest["projector"]["show"]
    assert manifest["projector"]["wait_after_frame_s"] == 0.1
    checklist = (folder / "checklist.txt").read_text()
    assert checklist.count("\n[ ] ") == 6 + len(groups) + 1 and "26 x 26 squares of 5 mm" in checklist
    assert sorted(p.name for p in folder.iterdir()) == ["board.svg", "checklist.txt", "frames",
                                                       "manifest.json", "projector"]


def test_showing_the_plans_files_as_other_software_would_gives_the_saved_captures(filled):
    import zlib

    folder, manifest, _ = filled
    for f in (f for g in manifest["groups"] for f in g["frames"]):  # the files are the frames
        png = cv2.imread(str(folder / PROJECTOR_DIR / f"{f['name']}.png"), cv2.IMREAD_UNCHANGED)
        assert zlib.crc32(np.ascontiguousarray(png[None]).tobytes()) == f["crc32"], f["name"]
    # the exposure bracket (exposure factors) and the 40 mm board (another station)
    groups = [manifest["groups"][3], manifest["groups"][4]]
    for name, image in _fill(folder, manifest, groups).items():
        saved = tifffile.imread(folder / FRAMES_DIR / f"{name}.tiff")
        np.testing.assert_array_equal(image, saved, err_msg=name)


def test_offline_calibration_equals_the_live_one_through_the_same_frames(filled, tmp_path):
    from engine.calib.io import load_calibration
    from engine.calib.procedure import compare_with_truth
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    folder, _, live = filled
    result = sac("calibrate", "--from", folder, "--out", tmp_path / "offline.json")
    assert result.returncode == 0, result.stderr
    offline = load_calibration(tmp_path / "offline.json", rig_name="demo")
    same = compare_with_truth(offline, live)
    assert same["max_ref_px"] <= 0.05 and same["min_iou"] == 1.0, same
    truth = compare_with_truth(offline, calibration_from_truth(build_rig(load_rig("demo"))))
    # measured: mean 0.107, max 0.368 ref px (one depth; the worst corner of the grid), the
    # board's corners found the same whatever ran before (engine.calib.board seeds OpenCV)
    assert truth["mean_ref_px"] <= 0.2 and truth["max_ref_px"] <= 0.45, truth
    assert truth["parallax_rel_err"] < 0.01, truth
    print(f"offline vs live: max {same['max_ref_px']:.4f} ref px; vs truth: mean "
          f"{truth['mean_ref_px']:.3f}, max {truth['max_ref_px']:.3f} ref px")


def test_a_missing_capture_is_one_line_naming_it(filled, tmp_path):
    import shutil

    folder, manifest, _ = filled
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    name = manifest["groups"][3]["frames"][0]["name"]
    (copy / FRAMES_DIR / f"{name}.tiff").unlink()
    result = sac("calibrate", "--from", copy, "--out", tmp_path / "c.json")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert f"1 of {manifest['frames']} captures missing" in result.stderr and name in result.stderr
    assert not (tmp_path / "c.json").exists()


def test_a_raw_capture_is_read_as_the_raw_folder_camera_decodes_it(shared_data, tmp_path):
    """A RAW capture becomes the folder camera's linear frame in the rig camera's codes."""
    import shutil

    from engine.base.frames import FrameFormat
    from engine.bench.calib_plan import read_capture
    from engine.devices.folder_camera import FolderCamera

    raw = tmp_path / "000007.KDC"
    shutil.copy(shared_data / "raw-kodak-dc50/RAW_KODAK_DC50.KDC", raw)
    with FolderCamera(tmp_path, include_existing=True, stable_s=0.0) as camera:
        linear = camera.capture(timeout_s=5).image[0]
    fmt = FrameFormat(1, linear.shape, "uint16", white_level=4095)
    codes = read_capture(raw, fmt)
    assert codes.dtype == np.uint16 and codes.shape == linear.shape
    # the same frame: codes / white is the folder camera's linear image, to rounding
    inside = (linear >= 0) & (linear <= 1)
    assert inside.mean() > 0.99
    err = np.abs(codes[inside] / 4095.0 - linear[inside])
    assert err.max() <= 0.5 / 4095 + 1e-7, err.max()
    assert codes.max() > 1000  # the picture's light, not a black frame


def _linked_copy(folder, tmp_path, replace):
    """The plan folder as hard links (the frames need not be copied; a symbolic link out of
    the folder is refused like a session's), ``replace(copy_frames, path)`` deciding for each
    capture: True when it wrote its own file instead of the link."""
    import os

    import shutil

    copy = tmp_path / "copy"
    (copy / FRAMES_DIR).mkdir(parents=True)
    shutil.copy(folder / "manifest.json", copy / "manifest.json")
    for path in sorted((folder / FRAMES_DIR).iterdir()):
        if not replace(copy / FRAMES_DIR, path):
            os.link(path, copy / FRAMES_DIR / path.name)
    return copy


def _calibrate_fails_with_one_line(copy, tmp_path):
    result = sac("calibrate", "--from", copy, "--out", tmp_path / "c.json", "--quiet")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert not (tmp_path / "c.json").exists()
    return result.stderr


def test_a_corrupt_raw_capture_is_one_line_naming_it(filled, tmp_path):
    folder, manifest, _ = filled
    first = manifest["groups"][0]["frames"][0]["name"]

    def corrupt(frames, path):
        if path.stem == first:
            (frames / f"{first}.NEF").write_bytes(b"\x00not a raw file" * 64)
        return path.stem == first

    error = _calibrate_fails_with_one_line(_linked_copy(folder, tmp_path, corrupt), tmp_path)
    assert f"{first}.NEF" in error and "could not be read" in error


@pytest.mark.parametrize("index, says", [
    (8, "the card's Gray code changed on"),  # among the card's own Gray code: no id fits there
    (40, "the camera showed frame id")])  # P0's Gray code: the id on the card
def test_a_late_capture_in_the_folder_is_one_line_naming_it(filled, tmp_path, index, says):
    """A capture that repeats the one before it (what a late frame looks like) is named."""
    folder, manifest, _ = filled
    names = [f["name"] for f in manifest["groups"][0]["frames"]]

    def late(frames, path):
        if path.stem == names[index]:
            # a link to the capture before it, inside the plan folder (links out are refused)
            (frames / path.name).symlink_to(f"{names[index - 1]}{path.suffix}")
        return path.stem == names[index]

    error = _calibrate_fails_with_one_line(_linked_copy(folder, tmp_path, late), tmp_path)
    assert f"{names[index]}.tiff: {says}" in error and "late capture" in error, error
    print(error.strip())

"""Calibration with other software: every calibration frame written ahead, calibrated offline.

``write_calibration_plan`` runs the calibration procedure once on the simulated bench of the
rig's *design*, with the Gray codes on the design's projector regions, and records what it
shows: each frame (``projector/<name>.png``), its frame id, the station it is shown at (the
screen or the board at a depth, which the operator sets up before the group) and the camera
exposure (as a factor of the base exposure). Because no frame depends on a capture, the same
frames serve any bench built to that design. The operator, or any capture software, shows
the frames in order and saves each capture as ``frames/<name>.tiff`` (or PNG, or the camera's
RAW file, decoded linearly as the folder camera does);
``plan_stations`` then replays the folder to the unchanged procedure, which checks that each
frame it shows is the plan's next one; every capture is checked to show its frame
(``engine.bench.frame_check``: the plan's frames carry their ids), and a late one is one line
naming its file. See docs/calibration.md.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from engine.bench.camera_passthrough import CameraPassThrough
from engine.errors import SacError

from engine.bench.plan_manifest import (CAPTURE_SUFFIXES, FRAMES_DIR, MANIFEST,  # noqa: F401
                                        PROJECTOR_DIR, SCHEMA, VERSION, capture_path,
                                        read_calibration_plan)


def instruction(surface: str, depth_mm: float) -> str:
    """What the operator does before a group of frames."""
    what = "the diffuse white screen" if surface == "screen" else "the checker board"
    where = "at the vergence point (the focal plane)" if depth_mm == 0 else \
        f"{depth_mm:g} mm in front of the vergence point, parallel to the focal plane"
    return f"Place {what} {where}."


def _crc(frame: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(frame).tobytes())


class _Recording(CameraPassThrough):
    """Ports that pass through to a station's ports and note every frame and exposure (and,
    with ``save_captures``, save each capture where the plan's operator would)."""

    def __init__(self, projector, camera, group: dict, out: Path, counter: list, base_s: float,
                 save_captures: bool = False):
        self.projector, self.camera, self.group = projector, camera, group
        self.out, self.counter, self.base_s = out, counter, base_s
        self.save_captures = save_captures
        self.frame_shape = projector.frame_shape

    # projector side
    def show(self, frame, *, frame_id):
        from engine.imageio import write_png

        name = f"{self.counter[0]:06d}"
        self.counter[0] += 1
        write_png(self.out / PROJECTOR_DIR / f"{name}.png", np.asarray(frame)[0])
        self.group["frames"].append({"name": name, "frame_id": int(frame_id), "crc32": _crc(frame),
                                     "exposure_factor": self.camera.exposure_s / self.base_s})
        return self.projector.show(frame, frame_id=frame_id)

    # camera side
    def capture(self, *, timeout_s: float = 5.0):
        captured = self.camera.capture(timeout_s=timeout_s)
        if self.save_captures:
            from engine.storage.atomic import write_bytes
            from engine.tiffio import encode_tiff

            name = self.group["frames"][-1]["name"]  # the frame just shown
            write_bytes(self.out / FRAMES_DIR / f"{name}.tiff",
                        encode_tiff(np.asarray(captured.image)[0], axes="YX"), fsync=False,
                        what="calibration capture")
        return captured


DEFAULT_WAIT_S = 0.1  # after a frame is shown, before the exposure: a projector's latency


def write_calibration_plan(out, rig="demo", *, depths_mm=(40.0, 80.0), board_square_mm=5.0,
                           radiometry: bool = True, seed: int = 0, save_captures: bool = False,
                           wait_after_frame_s: float = DEFAULT_WAIT_S, progress=None):
    """Write the plan folder ``out`` for ``rig``; returns (manifest, Calibration of the dry run).

    The dry run's calibration is what the simulated design bench measures through these very
    frames: ``sac calibrate --from`` on captures of that bench gives the same numbers.
    ``save_captures`` also fills ``frames/`` with the dry run's own captures: the folder as
    capture software on that bench would leave it (a worked example, and the tests' fixture
    without showing every frame a second time).

    Every option is checked before anything is written (depths finite, > 0, distinct, at most
    ``engine.storage.limits.MAX_CALIBRATION_DEPTHS`` and short of the rig's focal distance); the folder is built under a hidden
    name and renamed into place when whole, so a refusal or Ctrl-C leaves nothing behind.
    Beside ``manifest.json`` go ``board.svg`` (the checker board to print at scale) and
    ``checklist.txt`` (what to do, in order).
    """
    from engine.bench.plan_sheets import BOARD_FILE, CHECKLIST_FILE, board_svg, checklist_text
    from engine.calib.procedure import calibrate, check_depths, layout_of_rig
    from engine.devices.sim_stations import simulated_stations
    from engine.rigs.schema import load_rig, load_rig_document
    from engine.sim.scene import load_scene_document
    from engine.sim.truth import calibration_from_truth
    from engine.storage.atomic import write_json, write_text
    from engine.storage.limits import MAX_SETTLE_S, check_number
    from engine.storage.outputs import check_output_folder, only_lock_inside, staged_folder

    out = check_output_folder(out, what="plan folder")
    if out.exists() and not only_lock_inside(out):  # before the minute of the dry run
        raise SacError(f"plan folder {str(out)!r} already exists and is not empty; choose "
                       "another --out or remove it")
    check_number(board_square_mm, name="board_square_mm", unit="mm", positive=True, high=1000.0)
    check_number(wait_after_frame_s, name="wait_after_frame_s", unit="s", low=0.0,
                 high=MAX_SETTLE_S)
    layout = layout_of_rig(rig)
    stations = simulated_stations(rig, seed=seed, board_square_mm=board_square_mm)
    depths_mm = check_depths(depths_mm, name="--depths", focal_distance_mm=calibration_from_truth(
        stations.geometry).focal_distance_mm)
    board_mm = load_scene_document("target")["objects"][0]["size_mm"]  # the simulated board's
    squares_rc = tuple(int(round(v / board_square_mm)) for v in board_mm[::-1])
    if min(squares_rc) < 4 or max(squares_rc) > 400:
        raise SacError(f"board_square_mm {board_square_mm:g} gives a board of {squares_rc[0]} x "
                       f"{squares_rc[1]} squares ({board_mm[0]:g} mm wide); choose 0.5 to 30 mm")
    groups, counter, state = [], [0], {}
    with staged_folder(out, what="plan folder") as stage:
        (stage / PROJECTOR_DIR).mkdir()
        (stage / FRAMES_DIR).mkdir()

        def devices_at(surface, depth_mm):
            projector, camera = stations(surface, depth_mm)
            state.setdefault("base_s", float(camera.exposure_s))
            if not groups or (groups[-1]["surface"], groups[-1]["depth_mm"]) != (surface, float(depth_mm)):
                groups.append({"surface": surface, "depth_mm": float(depth_mm),
                               "instruction": instruction(surface, float(depth_mm)), "frames": []})
            if state.get("rec") is None or state["rec"].group is not groups[-1]:  # one per group
                state["rec"] = _Recording(projector, camera, groups[-1], stage, counter,
                                          state["base_s"], save_captures)
            return state["rec"], state["rec"]

        from engine.bench.frame_check import checked_stations

        # outside the recording, so that the plan's frames carry their ids as the replay shows them
        calibration = calibrate(checked_stations(devices_at, layout.frame_id), layout,
                                depths_mm=depths_mm, board_square_mm=board_square_mm,
                                radiometry=radiometry, code_regions=layout.projector_regions,
                                progress=progress)
        manifest = {"schema": SCHEMA, "schema_version": VERSION, "rig": load_rig(rig).name,
                    "rig_document": load_rig_document(rig),
                    "options": {"depths_mm": [float(d) for d in depths_mm],
                                "board_square_mm": float(board_square_mm),
                                "radiometry": bool(radiometry)},
                    "camera": {"base_exposure_s": state["base_s"],
                               "format": list(layout.camera_format.array_shape),
                               "dtype": layout.camera_format.dtype},
                    "projector": {"shape_rc": list(layout.projector_format.shape_rc),
                                  "show": "each projector/<name>.png fullscreen, unscaled: one "
                                          "image pixel per projector pixel (no scaling, keystone "
                                          "or colour management)",
                                  "wait_after_frame_s": float(wait_after_frame_s)},
                    "board": {"squares_rc": list(squares_rc), "square_mm": float(board_square_mm),
                              "file": BOARD_FILE,
                              "print": "at 100 % (no fit to page); one square must measure "
                                       f"{board_square_mm:g} mm"},
                    "checklist": CHECKLIST_FILE,
                    "save_captures_as": ("frames/<name>.tiff (16-bit TIFF or PNG, unscaled sensor "
                                         "codes), or the camera RAW file (e.g. <name>.CR2; its "
                                         "half-size green image must be the rig camera's frame)"),
                    "frames": counter[0], "groups": groups}
        write_text(stage / BOARD_FILE, board_svg(squares_rc, board_square_mm), what="board")
        write_text(stage / CHECKLIST_FILE, checklist_text(manifest, folder_name=str(out)),
                   what="checklist")
        write_json(stage / MANIFEST, manifest, what="calibration plan")
    return manifest, calibration


class _Replay:
    """Ports replaying a plan folder: ``show`` checks the frame is the plan's next one,
    ``capture`` returns the capture saved for it."""

    def __init__(self, folder: Path, entries: list, fmt, base_s: float):
        self.folder, self.entries, self.fmt, self.base_s = folder, entries, fmt, base_s
        self.frame_shape = fmt.array_shape
        self.exposure_s = base_s
        self.next = 0
        self.current = None

    def show(self, frame, *, frame_id):
        from engine.base.ports import Presented

        if self.next >= len(self.entries):
            raise SacError("the calibration shows more frames than the plan holds (plan made by "
                           "another sac version?)")
        entry = self.entries[self.next]
        if _crc(frame) != entry["crc32"]:
            raise SacError(f"frame {entry['name']}: the procedure shows another frame than the "
                           "plan's (plan made by another sac version or for another rig?)")
        self.current = entry
        self.next += 1
        return Presented(int(frame_id), 0.0)

    def capture(self, *, timeout_s: float = 5.0):
        from engine.base.ports import CapturedFrame

        name = self.current["name"]
        want = self.current["exposure_factor"] * self.base_s
        if abs(self.exposure_s - want) > 1e-9 * want:
            raise SacError(f"frame {name}: the plan says exposure {want:g} s, the procedure asks "
                           f"{self.exposure_s:g} s")
        path = capture_path(self.folder, name)
        if path is None:
            raise SacError(f"capture of frame {name} missing: save it as "
                           f"{self.folder / FRAMES_DIR / name}.tiff")
        image = read_capture(path, self.fmt)
        if image.shape != tuple(self.fmt.shape_rc) or image.dtype != np.dtype(self.fmt.dtype):
            raise SacError(f"{path.name}: {image.shape[1]}x{image.shape[0]} {image.dtype}, the "
                           f"rig's camera gives {self.fmt.shape_rc[1]}x{self.fmt.shape_rc[0]} "
                           f"{self.fmt.dtype}")
        return CapturedFrame(image[None], 0.0, self.exposure_s, source_path=str(path))


def read_capture(path, fmt) -> np.ndarray:
    """A saved capture in the camera format ``fmt``'s codes: TIFF/PNG as stored, camera RAW
    decoded linearly by the folder camera's decoder (half-size green) and scaled to the
    format's white level (``engine.devices.raw_linear.codes_from_linear``)."""
    from engine.devices.folder_camera import decode_capture_file
    from engine.devices.raw_linear import codes_from_linear

    image, meta = decode_capture_file(path, mode="green")
    if meta["decoded"] == "raw-linear":
        image = codes_from_linear(image, white_level=fmt.saturation_level, dtype=fmt.dtype)
    return image


def plan_stations(folder):
    """(devices_at, layout, options) replaying a filled plan folder to ``calibrate``.

    Every capture is checked to exist before anything is computed, so a missing one is one
    line naming it rather than a failure minutes into the fits.
    """
    from engine.calib.procedure import layout_of_rig
    from engine.rigs.schema import rig_from_dict

    folder = Path(folder)
    manifest = read_calibration_plan(folder)
    missing = [f["name"] for g in manifest["groups"] for f in g["frames"]
               if capture_path(folder, f["name"]) is None]
    if missing:
        raise SacError(f"{len(missing)} of {manifest['frames']} captures missing in "
                       f"{folder / FRAMES_DIR}, first {missing[0]}.tiff")
    layout = layout_of_rig(rig_from_dict(manifest["rig_document"],
                                         origin=f"{folder / MANIFEST} (rig_document)"))
    base_s = float(manifest["camera"]["base_exposure_s"])
    groups = iter(manifest["groups"])
    state = {}

    def devices_at(surface, depth_mm):
        current = state.get("group")
        if current is None or (current["surface"], current["depth_mm"]) != (surface, float(depth_mm)):
            if current is not None and state["ports"].next < len(current["frames"]):
                raise SacError(f"plan group {current['instruction']!r} has frames the procedure "
                               "did not show")
            current = next(groups, None)
            if current is None or (current["surface"], current["depth_mm"]) != (surface, float(depth_mm)):
                raise SacError(f"the procedure asks for the {surface} at {depth_mm:g} mm where the "
                               "plan has another station")
            state["group"] = current
            state["ports"] = _Replay(folder, current["frames"], layout.camera_format, base_s)
        return state["ports"], state["ports"]

    def finished() -> None:
        """Raise unless every frame of the plan was shown."""
        left = sum(1 for _ in groups)
        if left or ("ports" in state and state["ports"].next < len(state["group"]["frames"])):
            raise SacError("the procedure ended before the plan's last frame (plan made by "
                           "another sac version?)")

    devices_at.finished = finished
    return devices_at, layout, manifest["options"]

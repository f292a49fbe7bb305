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

SCHEMA, VERSION = "sac-calibration-plan", 1
PROJECTOR_DIR, FRAMES_DIR, MANIFEST = "projector", "frames", "manifest.json"
# TIFF/PNG as stored; camera RAW (engine.devices.raw_linear.RAW_SUFFIXES) is accepted too
CAPTURE_SUFFIXES = (".tiff", ".tif", ".png")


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


def write_calibration_plan(out, rig="demo", *, depths_mm=(40.0, 80.0), board_square_mm=5.0,
                           radiometry: bool = True, seed: int = 0, save_captures: bool = False,
                           progress=None):
    """Write the plan folder ``out`` for ``rig``; returns (manifest, Calibration of the dry run).

    The dry run's calibration is what the simulated design bench measures through these very
    frames: ``sac calibrate --from`` on captures of that bench gives the same numbers.
    ``save_captures`` also fills ``frames/`` with the dry run's own captures: the folder as
    capture software on that bench would leave it (a worked example, and the tests' fixture
    without showing every frame a second time).
    """
    from engine.calib.procedure import calibrate, layout_of_rig
    from engine.devices.sim_stations import simulated_stations
    from engine.rigs.schema import load_rig, load_rig_document
    from engine.storage.atomic import write_json

    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise SacError(f"plan folder {str(out)!r} already exists and is not empty")
    layout = layout_of_rig(rig)
    (out / PROJECTOR_DIR).mkdir(parents=True)
    (out / FRAMES_DIR).mkdir()
    stations = simulated_stations(rig, seed=seed, board_square_mm=board_square_mm)
    groups, counter, state = [], [0], {}

    def devices_at(surface, depth_mm):
        projector, camera = stations(surface, depth_mm)
        state.setdefault("base_s", float(camera.exposure_s))
        if not groups or (groups[-1]["surface"], groups[-1]["depth_mm"]) != (surface, float(depth_mm)):
            groups.append({"surface": surface, "depth_mm": float(depth_mm),
                           "instruction": instruction(surface, float(depth_mm)), "frames": []})
        if state.get("rec") is None or state["rec"].group is not groups[-1]:  # one per group
            state["rec"] = _Recording(projector, camera, groups[-1], out, counter, state["base_s"],
                                      save_captures)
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
                            "board_square_mm": float(board_square_mm), "radiometry": bool(radiometry)},
                "camera": {"base_exposure_s": state["base_s"],
                           "format": list(layout.camera_format.array_shape),
                           "dtype": layout.camera_format.dtype},
                "save_captures_as": ("frames/<name>.tiff (16-bit TIFF or PNG, unscaled sensor codes), "
                                     "or the camera RAW file (e.g. <name>.CR2; its half-size "
                                     "green image must be the rig camera's frame)"),
                "frames": counter[0], "groups": groups}
    write_json(out / MANIFEST, manifest, what="calibration plan")
    return manifest, calibration


def read_calibration_plan(folder) -> dict:
    from engine.storage.json_reader import read_versioned

    return read_versioned(Path(folder) / MANIFEST, what="calibration plan", schema=SCHEMA,
                          version=VERSION)


def capture_path(folder, name: str) -> Path | None:
    """The capture saved for frame ``name`` (TIFF/PNG first, else camera RAW), or None."""
    from engine.devices.raw_linear import is_raw_path

    for suffix in CAPTURE_SUFFIXES:
        path = Path(folder) / FRAMES_DIR / f"{name}{suffix}"
        if path.is_file():
            return path
    raws = sorted(p for p in (Path(folder) / FRAMES_DIR).glob(f"{name}.*") if is_raw_path(p))
    return raws[0] if raws else None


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
    layout = layout_of_rig(rig_from_dict(manifest["rig_document"]))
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

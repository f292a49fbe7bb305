"""Writing a session: create it, append frames as they arrive, resume it after a crash.

The writer keeps nothing per frame in memory (the journal on disk is the record), so a
1000-trial session costs what a 10-trial one does.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from engine.base.plan import Plan, Step
from engine.calib.structure import Calibration
from engine.base.ports import CapturedFrame
from engine.errors import SacError
from engine.sessions import manifest as mf
from engine.sessions.frames import as_stack, write_frame
from engine.sessions.journal import Journal, whole_prefix

# Names the writer itself produces in frames/: "<6-digit step>_<kind>[_<trial>][_c<k>].<ext>"
_OWN_NAME = re.compile(r"^(\d{6})_[a-z]+(?:_\d{4})?(?:_c\d+)?\.[A-Za-z0-9]+(?:\.tmp)?$")


def _json_ready(value: dict) -> dict:
    try:
        json.dumps(value, allow_nan=False)
        return value
    except (TypeError, ValueError):
        return {}


class SessionWriter:
    """Appends a session's frames, in step order, durably.

    Use ``SessionWriter.create`` for a new session and ``SessionWriter.resume`` to continue one.

    Attributes
    ----------
    folder : the session folder.
    plan, calibration : what the manifest says.
    next_index : the first step not yet written.
    """

    def __init__(self, folder: Path, manifest: dict, next_index: int, *, fsync: bool = True):
        self.folder = folder
        self.manifest = manifest
        self.plan: Plan = mf.manifest_plan(manifest)
        self.calibration: Calibration = mf.manifest_calibration(manifest)
        self.frames_dir, journal_path = mf.manifest_paths(folder, manifest)
        self.next_index = next_index
        self.fsync = fsync
        fmt = self.calibration.camera_format  # the bit depth recorded in each frame's TIFF
        self._bit_depth = int(fmt.white_level).bit_length() if fmt.white_level else \
            8 * np.dtype(fmt.dtype).itemsize
        self._journal = Journal(journal_path, fsync=fsync)

    # Opening ---------------------------------------------------------------------------
    @classmethod
    def create(cls, folder, plan: Plan, calibration: Calibration, *, rig: dict | None = None,
               acquisition: dict | None = None, fsync: bool = True) -> "SessionWriter":
        """Create a new session folder (it must not exist, or be empty)."""
        folder = Path(folder)
        if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
            raise SacError(f"session folder {str(folder)!r} already exists and is not empty "
                           "(resume it, or choose another --out)")
        manifest = mf.build_manifest(plan, calibration, rig=rig, acquisition=acquisition)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / mf.FRAMES_DIR).mkdir(exist_ok=True)
        mf.write_json_atomic(folder / mf.MANIFEST_NAME, manifest)
        return cls(folder, manifest, 0, fsync=fsync)

    @classmethod
    def resume(cls, folder, *, fsync: bool = True) -> "SessionWriter":
        """Reopen a session to continue it from its first missing step.

        Keeps every journal entry whose files are whole, truncates the journal after them, and
        removes the files of the step that was in flight (temporary or unjournaled files with
        the writer's own names). A file it did not write stops it with ``SacError`` before
        anything is changed.
        """
        folder = Path(folder)
        manifest = mf.read_manifest(folder)
        if manifest.get("kind", "session") != "session":
            raise SacError(f"{str(folder)!r} is a plan folder, not an acquisition session")
        plan = mf.manifest_plan(manifest)
        frames_dir, journal_path = mf.manifest_paths(folder, manifest)
        good, good_bytes, owned = whole_prefix(journal_path, plan, folder)
        stale = []
        if frames_dir.is_dir():
            for path in sorted(frames_dir.iterdir()):
                rel = f"{frames_dir.name}/{path.name}"
                if rel in owned:
                    continue
                match = _OWN_NAME.match(path.name)
                if not path.is_file() or not match:
                    raise SacError(f"session {str(folder)!r}: unexpected {rel!r} in the frames "
                                   "folder; move it away before resuming")
                stale.append(path)
        # Everything checked: now change the folder.
        frames_dir.mkdir(exist_ok=True)
        for path in stale:
            path.unlink()
        if journal_path.exists() and journal_path.stat().st_size != good_bytes:
            with open(journal_path, "r+b") as fh:
                fh.truncate(good_bytes)
                fh.flush()
        return cls(folder, manifest, good, fsync=fsync)

    # Writing ---------------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        return self.next_index >= len(self.plan)

    def check_image(self, image: np.ndarray, *, what: str = "camera frame") -> np.ndarray:
        """The image as a (count, rows, cols[, ch]) stack; ``SacError`` if it has the wrong size."""
        return as_stack(image, self.calibration.camera_format, what=what)

    def write(self, step: Step, captured: CapturedFrame, *, attempts: int = 1,
              seen_id: int | None = None) -> dict:
        """Write ``captured`` as ``step``'s frame, then journal it. Returns the journal entry."""
        if step.index != self.next_index:
            raise SacError(f"session writer: step {step.index} arrived, expected step "
                           f"{self.next_index} (frames are written in plan order)")
        stack = self.check_image(captured.image, what=f"camera frame of step {step.index}")
        entry = {**step.to_dict()}
        entry["step"] = entry.pop("index")
        entry.update(write_frame(self.frames_dir, step.name, stack,
                                 source_path=captured.source_path, fsync=self.fsync,
                                 bit_depth=self._bit_depth))
        if entry["format"] == "raw":
            entry["raw_mode"] = str(captured.meta.get("mode", "green"))
        entry.update(seen_id=seen_id, attempts=int(attempts),
                     timestamp_s=float(captured.timestamp_s),
                     exposure_s=float(captured.exposure_s), gain=float(captured.gain),
                     written_utc=mf.utc_now(), meta=_json_ready(dict(captured.meta)))
        self._journal.append(entry)
        self.next_index += 1
        return entry

    def finish(self) -> None:
        """Record the completion time in the manifest once every step is written."""
        if self.complete and not self.manifest.get("completed_utc"):
            self.manifest = {**self.manifest, "completed_utc": mf.utc_now()}
            mf.write_json_atomic(self.folder / mf.MANIFEST_NAME, self.manifest)

    def close(self) -> None:
        self._journal.close()

    def __enter__(self) -> "SessionWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""Writing a session: create it, append frames as they arrive, resume it after a crash.

The writer keeps nothing per frame in memory (the journal on disk is the record), so a
1000-trial session costs what a 10-trial one does.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np

from engine.base.plan import Plan, Step
from engine.calib.structure import Calibration
from engine.base.ports import CapturedFrame
from engine.errors import SacError
from engine.sessions import manifest as mf
from engine.base.frames import as_stack
from engine.sessions.frames import write_frame
from engine.sessions.journal import Journal, entry_line, whole_prefix
from engine.storage import atomic
from engine.storage.limits import check_disk
from engine.storage.lock import LOCK_NAME, FolderLock
from engine.storage.outputs import staging

# Names the writer itself produces in frames/: "<6-digit step>_<kind>[_<trial>][_c<k>].<ext>"
_OWN_NAME = re.compile(r"^(\d{6})_[a-z]+(?:_\d{4})?(?:_c\d+)?\.[A-Za-z0-9]+(?:\.tmp)?$")


def _json_ready(value: dict) -> dict:
    try:
        json.dumps(value, allow_nan=False)
        return value
    except (TypeError, ValueError):
        return {}


def is_unstarted(folder: Path) -> bool:
    """True for an empty folder, or one a crash left before any frame was journaled: nothing
    but an empty ``frames/``, an empty journal, a lock file and temporary manifest files."""
    for path in folder.iterdir():
        name, link = path.name, path.is_symlink()
        if name == mf.FRAMES_DIR and path.is_dir() and not link and not any(path.iterdir()):
            continue
        if name == mf.JOURNAL_NAME and path.is_file() and not link and path.stat().st_size == 0:
            continue
        if name in (LOCK_NAME, mf.MANIFEST_NAME + atomic.TMP_SUFFIX) and path.is_file() and not link:
            continue
        return False
    return True


def session_bytes(plan: Plan, calibration: Calibration) -> int:
    """Disk space the frames of ``plan`` take (uncompressed TIFF, one file per camera)."""
    fmt = calibration.camera_format
    frame = int(np.prod(fmt.array_shape)) * np.dtype(fmt.dtype).itemsize + 4096 * fmt.count
    return frame * len(plan) + 1024 * len(plan)  # + a journal line per step


def _truncate(path: Path, size: int) -> None:
    with open(path, "r+b") as fh:
        fh.truncate(size)
        fh.flush()
        os.fsync(fh.fileno())


class SessionWriter:
    """Appends a session's frames, in step order, durably.

    Use ``SessionWriter.create`` for a new session and ``SessionWriter.resume`` to continue one.

    Attributes
    ----------
    folder : the session folder.
    plan, calibration : what the manifest says.
    next_index : the first step not yet written.
    """

    def __init__(self, folder: Path, manifest: dict, next_index: int, *, fsync: bool = True,
                 lock: FolderLock | None = None):
        self.folder = folder
        self._lock = lock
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
        # intact steps after a re-taken one (resume): journaled again once the gap is filled
        self._kept: dict[int, bytes] = {}
        self._cut_at: int | None = None

    # Opening ---------------------------------------------------------------------------
    @classmethod
    def create(cls, folder, plan: Plan, calibration: Calibration, *, rig: dict | None = None,
               acquisition: dict | None = None, fsync: bool = True) -> "SessionWriter":
        """Create a new session folder (it must not exist, be empty, or be what a crash left
        before a session's manifest existed).

        Everything that can be refused is checked first (NaN in the manifest, disk space for
        every frame); the folder is then built under a hidden name beside the target, locked,
        and renamed into place with its manifest, so a refused or killed command leaves no
        folder that blocks a rerun.
        """
        folder = Path(folder)
        manifest = mf.build_manifest(plan, calibration, rig=rig, acquisition=acquisition)
        text = atomic.dumps_json(manifest, what="the session manifest") + "\n"
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            raise SacError(f"session folder {str(folder)!r} is a file; choose another --out")
        if folder.exists() and not is_unstarted(folder):
            raise SacError(f"session folder {str(folder)!r} already exists and is not empty "
                           "(resume it, or choose another --out)")
        check_disk(folder, session_bytes(plan, calibration) + len(text),
                   what=f"a session of {len(plan)} steps")
        # Built under a hidden name and renamed whole; an existing folder (empty, or left by
        # a crash before its manifest) is replaced. The lock moves with it and stays held.
        with staging(folder, what="session", keep_lock=True, fsync=fsync) as lock:
            (lock.folder / mf.FRAMES_DIR).mkdir()
            atomic.write_text(lock.folder / mf.MANIFEST_NAME, text, fsync=fsync, what="manifest")
        return cls(folder, manifest, 0, fsync=fsync, lock=lock)

    @classmethod
    def resume(cls, folder, *, fsync: bool = True) -> "SessionWriter":
        """Reopen a session to continue it from its first missing step.

        Keeps every journal entry whose files are whole, truncates the journal after them, and
        removes the files of the step that was in flight (temporary or unjournaled files with
        the writer's own names). A file it did not write stops it with ``SacError`` before
        anything is changed; so does another process writing the session (the lock).
        """
        folder = Path(folder)
        if folder.is_dir() and not (folder / mf.MANIFEST_NAME).exists() and is_unstarted(folder):
            raise SacError(f"{str(folder)!r} has no manifest: the acquisition stopped before it "
                           "started; run the same command without --resume (the folder is reused)")
        mf.read_manifest(folder)  # "not a session" before a lock file is made in the folder
        lock = FolderLock(folder, what="session").acquire()
        try:
            return cls._resume_locked(folder, lock, fsync=fsync)
        except BaseException:
            lock.release()
            raise

    @classmethod
    def _resume_locked(cls, folder: Path, lock: FolderLock, *, fsync: bool) -> "SessionWriter":
        folder = Path(folder)
        manifest = mf.read_manifest(folder)
        if manifest.get("kind", "session") != "session":
            raise SacError(f"{str(folder)!r} is a plan folder, not an acquisition session")
        plan = mf.manifest_plan(manifest)
        frames_dir, journal_path = mf.manifest_paths(folder, manifest)
        good, good_bytes, owned, kept = whole_prefix(journal_path, plan, folder)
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
        remaining = len(plan) - good - len(kept)
        check_disk(folder, session_bytes(plan, mf.manifest_calibration(manifest)) * remaining
                   / max(len(plan), 1), what=f"resuming ({remaining} steps left)")
        # Everything checked: now change the folder.
        frames_dir.mkdir(exist_ok=True)
        for path in stale:
            path.unlink()
        writer = cls(folder, manifest, good, fsync=fsync, lock=lock)
        if journal_path.exists() and journal_path.stat().st_size != good_bytes:
            if kept:  # cut only when the gap is filled: a resume closed unused keeps them
                writer._cut_at = good_bytes
            else:
                _truncate(journal_path, good_bytes)
        writer._kept = kept
        return writer

    # Writing ---------------------------------------------------------------------------
    @property
    def kept_count(self) -> int:
        """Intact frames after the first missing step, kept by a resume."""
        return len(self._kept)

    @property
    def complete(self) -> bool:
        return self.next_index >= len(self.plan)

    def write(self, step: Step, captured: CapturedFrame, *, stack: np.ndarray | None = None,
              attempts: int = 1, seen_id: int | None = None) -> dict:
        """Write ``captured`` as ``step``'s frame, then journal it. Returns the journal entry.

        ``stack`` is the frame already converted at the port (``engine.base.frames.as_stack``,
        the sequencer's); without it the captured image is converted here."""
        if step.index != self.next_index:
            raise SacError(f"session writer: step {step.index} arrived, expected step "
                           f"{self.next_index} (frames are written in plan order)")
        if stack is None:
            stack = as_stack(captured.image, self.calibration.camera_format,
                             what=f"camera frame of step {step.index}")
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
        lines = [entry_line(entry)]
        self.next_index += 1
        while self.next_index in self._kept:  # the gap is filled: the kept steps follow it
            lines.append(self._kept.pop(self.next_index))
            self.next_index += 1
        if self._cut_at is None:
            for line in lines:
                self._journal.append_raw(line)
        else:
            self._replace_journal_after_cut(lines)
        return entry

    def _replace_journal_after_cut(self, lines: list[bytes]) -> None:
        """Drop the damaged step's line and put the re-taken and kept lines after the good
        prefix in one atomic replace: a crash leaves the old journal (whose kept lines a next
        resume keeps again) or the new one, never a journal cut short of the kept frames."""
        path = self._journal.path
        self._journal.close()
        with open(path, "rb") as fh:
            prefix = fh.read(self._cut_at)
        atomic.write_bytes(path, prefix + b"".join(lines), fsync=self.fsync, what="journal")
        self._journal = Journal(path, fsync=self.fsync)
        self._cut_at = None

    def missing_steps(self):
        """Iterator over the steps still to acquire, in order (the kept ones of a resume
        skipped); lazy, so a long plan costs no memory per step."""
        skip = frozenset(self._kept)
        return (s for s in self.plan.steps(self.next_index) if s.index not in skip)

    def finish(self) -> None:
        """Record the completion time in the manifest once every step is written."""
        if self.complete and not self.manifest.get("completed_utc"):
            self.manifest = {**self.manifest, "completed_utc": mf.utc_now()}
            mf.write_manifest(self.folder, self.manifest)

    def discard(self) -> None:
        """Remove a session this writer created when not one step was written (a device that
        failed to open, an interrupt before the first frame): it would only block a rerun."""
        self.close()
        if self.next_index:
            return
        try:
            with FolderLock(self.folder, what="session"):  # not if another writer took it over
                journal = self._journal.path
                if (not (self.frames_dir.is_dir() and any(self.frames_dir.iterdir()))
                        and (not journal.exists() or journal.stat().st_size == 0)):
                    shutil.rmtree(self.folder, ignore_errors=True)
        except SacError:
            pass

    def close(self) -> None:
        self._journal.close()
        if self._lock is not None:
            self._lock.release()

    def __enter__(self) -> "SessionWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""The append-only journal: one JSON line per step whose frame files are complete.

A line is appended (then flushed and fsynced) only after the step's files have their final
names, so every complete line names whole files and a crash leaves at most a partial last line
and the frame that was being written. Lines are in step order, from step 0, without gaps.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterator

from engine.base.plan import Plan
from engine.errors import SacError
from engine.sessions.frames import MAX_FRAME_FILE_BYTES, file_is_whole
from engine.sessions.manifest import regular_file
from engine.storage.paths import inside
from engine.storage.json_reader import parse_json

ENTRY_FIELDS = {"step", "kind", "trial", "frame_id", "files", "bytes", "crc32", "format",
                "shape", "dtype", "raw_mode", "seen_id", "attempts", "timestamp_s",
                "exposure_s", "gain", "written_utc", "meta", "projector"}
REQUIRED_FIELDS = ("step", "kind", "trial", "frame_id", "files", "bytes", "crc32", "shape", "dtype")


def entry_line(entry: dict) -> bytes:
    """The journal's encoding of one entry: compact JSON and a newline."""
    return (json.dumps(entry, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")


class Journal:
    """Appends entries to ``path`` durably (flush + fsync per line)."""

    def __init__(self, path: Path, *, fsync: bool = True):
        self.path = path
        self.fsync = fsync
        self._fh = open(path, "ab")

    def append(self, entry: dict) -> None:
        self.append_raw(entry_line(entry))

    def append_raw(self, line: bytes) -> None:
        """Append one complete line (a kept entry of an earlier run, see ``whole_prefix``)."""
        self._fh.write(line)
        self._fh.flush()
        if self.fsync:
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def check_entry(entry, plan: Plan, index: int, root: Path, *, where: str) -> list[Path]:
    """Validate a journal entry for step ``index``; return its files' paths (inside ``root``)."""
    if not isinstance(entry, dict):
        raise SacError(f"{where}: expected a JSON object")
    unknown = sorted(set(entry) - ENTRY_FIELDS)
    if unknown:
        raise SacError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}")
    missing = [k for k in REQUIRED_FIELDS if k not in entry]
    if missing:
        raise SacError(f"{where}: missing field {missing[0]!r}")
    if index >= len(plan):
        raise SacError(f"{where}: the plan has only {len(plan)} steps (extra frame)")
    step = plan.step(index)
    if entry["step"] != index:
        raise SacError(f"{where}: names step {entry['step']!r}, expected step {index} "
                       "(steps must be in order without gaps)")
    if ((entry["kind"], entry["trial"], entry["frame_id"], entry.get("projector"))
            != (step.kind, step.trial, step.frame_id, step.projector)):
        probe = "" if step.projector is None else f" of projector {step.projector}"
        raise SacError(f"{where}: step {index} is {entry['kind']!r} trial {entry['trial']!r} id "
                       f"{entry['frame_id']!r} projector {entry.get('projector')!r}, the plan says "
                       f"{step.kind!r}{probe} trial {step.trial!r} id {step.frame_id}")
    files, sizes, crcs = entry["files"], entry["bytes"], entry["crc32"]
    if not (isinstance(files, list) and isinstance(sizes, list) and isinstance(crcs, list)
            and 1 <= len(files) == len(sizes) == len(crcs) <= 256):
        raise SacError(f"{where}: 'files', 'bytes' and 'crc32' must be lists of equal length")
    if not all(isinstance(f, str) for f in files):
        raise SacError(f"{where}: field 'files' must hold file names, got {files!r}"[:200])
    for key, values, high in (("bytes", sizes, MAX_FRAME_FILE_BYTES), ("crc32", crcs, 2**32 - 1)):
        if not all(type(v) is int and 0 <= v <= high for v in values):
            raise SacError(f"{where}: field {key!r} must hold integers within [0, {high}], "
                           f"got {values!r}"[:200])
    return [inside(root, f, what=where) for f in files]


def iter_lines(path: Path) -> Iterator[tuple[int, bytes, int]]:
    """Yield (line number from 1, line bytes without newline, byte offset after the line).

    A last line without its newline is yielded with offset -1: it was being written when the
    process stopped.
    """
    offset = 0
    regular_file(path, what="journal")
    with open(path, "rb") as fh:
        for number, raw in enumerate(fh, start=1):
            complete = raw.endswith(b"\n")
            offset += len(raw)
            yield number, raw.rstrip(b"\n"), offset if complete else -1


def parse_line(raw: bytes, *, where: str):
    return parse_json(raw, source=where)


def whole_prefix(path: Path, plan: Plan, root: Path
                 ) -> tuple[int, int, set[str], dict[int, bytes]]:
    """How much of a journal can be kept on resume.

    Returns (number of good entries, byte length of the good prefix, relative file names the
    kept entries own, kept later entries). The prefix stops at a partial last line or the
    first entry whose files are not whole: the acquisition re-takes that step. Entries after
    it whose files are whole are kept too (step -> journal line with its newline), so one
    damaged frame does not cost the intact ones after it. Raises ``SacError`` for a complete
    line that is malformed, out of order or names a path outside ``root``.
    """
    good, good_bytes, owned, kept = 0, 0, set(), {}
    if not path.exists():
        return good, good_bytes, owned, kept
    index, hole = 0, False
    for number, raw, end in iter_lines(path):
        if end < 0:
            break
        # A crash can only leave a partial last line or an incomplete file; a complete line
        # that is malformed, out of order or points outside was not written by sac: refuse.
        entry = parse_line(raw, where=f"journal line {number}")
        paths = check_entry(entry, plan, index, root, where=f"journal line {number}")
        index += 1
        whole = all(file_is_whole(p, int(s), int(c))
                    for p, s, c in zip(paths, entry["bytes"], entry["crc32"]))
        if whole:
            owned.update(entry["files"])
            if hole:
                kept[entry["step"]] = raw + b"\n"
            else:
                good, good_bytes = good + 1, end
        else:
            hole = True
    return good, good_bytes, owned, kept

"""Reading a session back for reconstruction, read-only, with validation.

``open_session`` checks the manifest, that the journal names exactly one whole set of files
for every step of the plan (in order), that every path stays inside the folder, and that the
frames folder holds nothing else. ``iter_frames`` then yields ``(step, frame)`` in plan order,
checking each file's checksum and size against the journal and its shape against the camera
format. Nothing is ever written.

A folder without a journal (a ``sac plan`` folder whose ``frames/`` was filled by other
software, see ``docs/session-format.md``) is read by file name: step ``s`` is the file
``frames/<s.name>.<ext>`` (``_c<k>`` before the suffix for camera ``k`` of several), with a
TIFF, PNG or camera-RAW suffix.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from engine.base.plan import Plan, Step
from engine.calib.structure import Calibration
from engine.devices.raw_linear import RAW_SUFFIXES
from engine.errors import SacError
from engine.sessions import manifest as mf
from engine.sessions.frames import IMAGE_SUFFIXES, read_stack
from engine.sessions.journal import check_entry, iter_lines, parse_line

FRAME_SUFFIXES = frozenset(IMAGE_SUFFIXES) | RAW_SUFFIXES


@dataclass(frozen=True)
class Session:
    """A validated session folder (see ``open_session``).

    Attributes
    ----------
    folder : the session folder.
    manifest : its manifest (dict).
    plan, calibration : from the manifest.
    frames_dir : the frames folder.
    journal : the journal path, or None for frames written by other software.
    """

    folder: Path
    manifest: dict
    plan: Plan
    calibration: Calibration
    frames_dir: Path
    journal: Path | None

    @property
    def pattern(self) -> dict:
        return self.plan.pattern


def _journal_entries(session: Session) -> Iterator[tuple[Step, dict, list[Path]]]:
    index = 0
    for number, raw, end in iter_lines(session.journal):
        where = f"{session.journal.name} line {number}"
        if end < 0:
            raise SacError(f"session is incomplete: {where} is partial (resume the acquisition)")
        entry = parse_line(raw, where=where)
        paths = check_entry(entry, session.plan, index, session.folder, where=where)
        yield session.plan.step(index), entry, paths
        index += 1
    if index < len(session.plan):
        raise SacError(f"session is incomplete: it has frames for {index} of "
                       f"{len(session.plan)} steps, missing from step {index} "
                       "(resume the acquisition)")


def _named_files(session: Session, step: Step, listing: dict[str, list[Path]]) -> list[Path]:
    count = session.calibration.camera_format.count
    stems = [step.name] if count == 1 else [f"{step.name}_c{k}" for k in range(count)]
    paths = []
    for stem in stems:
        found = listing.get(stem, [])
        if not found:
            raise SacError(f"session is missing the frame of step {step.index} "
                           f"({session.frames_dir.name}/{stem}.tiff or another image suffix)")
        if len(found) > 1:
            raise SacError(f"step {step.index} has several frame files: "
                           f"{', '.join(sorted(p.name for p in found))}")
        # Frames written by other software carry no journal: check here what the journal
        # path checks (inside the session, a regular file, not a FIFO that blocks the read).
        rel = found[0].relative_to(session.folder).as_posix()
        path = mf.inside(session.folder, rel, what=f"frame of step {step.index}")
        paths.append(mf.regular_file(path, what=f"frame of step {step.index}"))
    return paths


def _listing(frames_dir: Path) -> dict[str, list[Path]]:
    listing: dict[str, list[Path]] = {}
    for path in frames_dir.iterdir():
        listing.setdefault(path.stem if path.suffix.lower() in FRAME_SUFFIXES else path.name,
                           []).append(path)
    return listing


def open_session(folder) -> Session:
    """Open a session folder read-only and check it is complete and consistent.

    Raises ``SacError`` for: no or invalid manifest (unknown fields, newer version), missing
    frames (incomplete journal or files), frames the journal does not name or the plan does not
    have, files whose size differs from the journal's, paths outside the folder.
    """
    folder = Path(folder)
    manifest = mf.read_manifest(folder)
    plan, calibration = mf.manifest_plan(manifest), mf.manifest_calibration(manifest)
    frames_dir, journal = mf.manifest_paths(folder, manifest)
    if not frames_dir.is_dir():
        raise SacError(f"session {str(folder)!r} has no {frames_dir.name}/ folder")
    session = Session(folder, manifest, plan, calibration, frames_dir,
                      journal if journal.exists() else None)
    named = set()
    if session.journal is not None:
        for step, entry, paths in _journal_entries(session):
            for path, size in zip(paths, entry["bytes"]):
                if not path.exists():
                    raise SacError(f"session is missing {path.name} (step {step.index})")
                mf.regular_file(path, what=f"frame of step {step.index}")
                if path.stat().st_size != size:
                    raise SacError(f"{path.name} has {path.stat().st_size} bytes, the journal "
                                   f"says {size}: the file is damaged (step {step.index})")
                named.add(path.resolve())
    else:
        listing = _listing(frames_dir)
        for step in plan.steps():
            named.update(p.resolve() for p in _named_files(session, step, listing))
    extra = sorted(p.name for p in frames_dir.iterdir() if p.resolve() not in named)
    if extra:
        more = f" and {len(extra) - 1} more" if len(extra) > 1 else ""
        raise SacError(f"session has a frame file no step names: "
                       f"{frames_dir.name}/{extra[0]}{more}")
    return session


def iter_frames(session: Session) -> Iterator[tuple[Step, np.ndarray]]:
    """Yield ``(step, frame)`` in plan order; frame is (count, rows, cols[, channels]).

    Each file is checked against its journal size and CRC-32 and its shape against the
    calibration's camera format (``SacError`` otherwise).
    """
    fmt = session.calibration.camera_format
    if session.journal is not None:
        for step, entry, paths in _journal_entries(session):
            checks = list(zip((int(b) for b in entry["bytes"]), (int(c) for c in entry["crc32"])))
            yield step, read_stack(paths, fmt, checks=checks,
                                   raw_mode=str(entry.get("raw_mode", "green")),
                                   what=f"frame of step {step.index}")
    else:
        listing = _listing(session.frames_dir)
        for step in session.plan.steps():
            yield step, read_stack(_named_files(session, step, listing), fmt,
                                   what=f"frame of step {step.index}")


def read_session(folder) -> Iterator[tuple[Step, np.ndarray]]:
    """``iter_frames(open_session(folder))``."""
    return iter_frames(open_session(folder))

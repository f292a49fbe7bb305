"""Output folders of commands (``sac reconstruct``, ``simulate``, ``demo``, ``refocus``,
``sweep``): checked before the work, locked while written, removed when a refused or failed
command made them, so nothing is left behind that blocks or confuses a rerun.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from engine.errors import SacError
from engine.storage.atomic import fsync_folder, write_error
from engine.storage.lock import LOCK_NAME, FolderLock


def check_output_folder(out, *, what: str = "output folder") -> Path:
    """Refuse ``out`` early (before minutes of work) when it cannot become a writable folder:
    it names a file, or its nearest existing parent is not a writable folder."""
    out = Path(out)
    if out.is_symlink() and not out.is_dir():
        raise SacError(f"{what} {str(out)!r} is a broken link; choose another --out")
    if out.exists() and not out.is_dir():
        raise SacError(f"{what} {str(out)!r} is a file; choose another --out")
    probe = out.absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise SacError(f"{what} {str(out)!r} cannot be made: {str(probe)!r} is a file")
    if not os.access(probe, os.W_OK | os.X_OK) or not _can_make_folder_in(probe):
        raise SacError(f"{what} {str(out)!r} cannot be written: {str(probe)!r} is not writable "
                       "(pick a folder you can write to)")
    return out


def _can_make_folder_in(parent: Path) -> bool:
    """Try it: os.access says yes to root everywhere, and pseudo file systems (/proc) refuse
    a mkdir that their permission bits allow."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".sac-probe-", dir=parent))
    except OSError:
        return False
    return True


def only_lock_inside(folder: Path) -> bool:
    """True for an empty folder or one holding only a stale lock file."""
    return all(p.name == LOCK_NAME for p in folder.iterdir())


@contextlib.contextmanager
def output_folder(out, *, what: str = "output folder") -> Iterator[Path]:
    """Make (or reuse) ``out``, hold its lock while the block writes into it, and remove what
    this call created if the block raises (the folder, or the parents it had to make).

    A folder that existed before is kept on failure (it may hold earlier results).
    """
    out = check_output_folder(out, what=what)
    created = None
    probe = out.absolute()
    while not probe.exists():
        created, probe = probe, probe.parent
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(out, exc, what=what) from exc
    lock = FolderLock(out, what=what)
    try:
        lock.acquire()
        yield out
    except BaseException:
        lock.release()
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        raise
    lock.release()


@contextlib.contextmanager
def staged_folder(out, *, what: str = "folder") -> Iterator[Path]:
    """Build a new folder whole or not at all: yield a locked hidden ``.NAME.creating`` beside
    ``out`` to write into; when the block ends it is renamed to ``out``; when the block raises
    (a refusal, a full disk, Ctrl-C) it is removed with the parents this call made, so a rerun
    finds nothing in its way. ``out`` may exist only empty (or holding a stale lock).
    """
    out = check_output_folder(out, what=what)
    if out.exists() and not only_lock_inside(out):
        raise SacError(f"{what} {str(out)!r} already exists and is not empty; choose another --out "
                       "or remove it")
    with staging(out, what=what) as lock:
        yield lock.folder


@contextlib.contextmanager
def staging(out: Path, *, what: str, keep_lock: bool = False,
            fsync: bool = False) -> Iterator[FolderLock]:
    """``staged_folder``'s build and rename, for a caller that has checked ``out`` itself (the
    session writer: ``engine.sessions.writer``).

    Yields the lock held on the hidden ``.NAME.creating`` beside ``out`` (``lock.folder`` is
    where to write; a stage a killed build left is removed first, unless its builder still
    runs). When the block ends, an ``out`` that exists (the caller allowed it: empty, or what a
    crash left) is removed unless another process holds it, and the stage is renamed to
    ``out``. ``keep_lock``: the lock moves with the folder and stays held (the caller releases
    it); ``fsync``: the parent folder is flushed after the rename. When anything raises, the
    stage and the parents this call made are removed, and an ``OSError`` becomes one line.
    """
    stage = out.with_name(f".{out.name}.creating")
    created = None
    probe = out.absolute().parent
    while not probe.exists():
        created, probe = probe, probe.parent
    lock = None
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if stage.exists():  # a build that was killed; refused while it still runs
            with FolderLock(stage, what=f"{what} being created"):
                pass
            shutil.rmtree(stage)
        stage.mkdir()
        lock = FolderLock(stage, what=what).acquire()
        yield lock
        if not keep_lock:
            lock.release()
            lock = None
        if out.exists():  # allowed by the caller; refused while another process holds it
            with FolderLock(out, what=what):
                pass
            shutil.rmtree(out)
        os.rename(stage, out)
        if lock is not None:
            lock.moved_to(out)
        if fsync:
            fsync_folder(out.parent)
    except BaseException as exc:
        if lock is not None:
            lock.release()
        shutil.rmtree(stage, ignore_errors=True)
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        if isinstance(exc, OSError):
            noun = what if what.endswith("folder") else f"{what} folder"
            raise write_error(out, exc, what=noun) from exc
        raise

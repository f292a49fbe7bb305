"""One way to write a file so that a crash leaves either the old file or the new one.

The data goes to ``<name>.tmp`` beside the target (created with mode 0666 so the process
umask sets the permissions, as for any file the user creates; ``mkstemp``'s 0600 would hide a
calibration from the rest of the lab), is flushed and fsynced, then ``os.replace``d over the
target and the folder is fsynced so the new name survives a power cut. The temporary name is
fixed (not random) so a reader or a resume recognises a leftover by its ``.tmp`` suffix; the
session lock keeps two writers off the same name. A failure removes the temporary file and
raises one ``SacError`` naming the file (the ``OSError`` stays as ``__cause__``, so callers
can tell a full disk by ``errno``).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
from pathlib import Path
from typing import Iterator

from engine.errors import SacError

TMP_SUFFIX = ".tmp"


def temp_path(path: Path, *, suffix: str = TMP_SUFFIX) -> Path:
    """The temporary name ``path`` is written under before it is moved into place."""
    path = Path(path)
    return path.with_name(path.name + suffix)


def fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_error(path: Path, exc: OSError, *, what: str = "") -> SacError:
    """A one-line ``SacError`` for an ``OSError`` while writing ``path``."""
    noun = "" if what.endswith(("folder", "file")) else " file"
    label = f"{what}{noun} {str(path)!r}" if what else repr(str(path))
    reason = exc.strerror or str(exc)
    hint = ""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        hint = "; free some space and run the command again"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        hint = "; pick a folder you can write to"
    return SacError(f"cannot write {label}: {reason}{hint}")


def _open_new(tmp: Path) -> int:
    # O_NOFOLLOW: a symlink planted at the temporary name must not redirect the write.
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0)
    return os.open(tmp, flags, 0o666)


def _unlink_quietly(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _commit(tmp: Path, path: Path, *, fsync: bool) -> None:
    os.replace(tmp, path)
    if fsync:
        fsync_folder(path.parent)


@contextlib.contextmanager
def _removed_on_failure(tmp: Path, path: Path, *, what: str):
    """Remove ``tmp`` when the block fails; an ``OSError`` becomes one ``SacError`` on ``path``."""
    try:
        yield
    except OSError as exc:
        _unlink_quietly(tmp)
        raise write_error(path, exc, what=what) from exc
    except BaseException:
        _unlink_quietly(tmp)
        raise


def write_bytes(path, data: bytes | bytearray | memoryview, *, fsync: bool = True,
                what: str = "") -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    Parameters
    ----------
    path : target file; its folder must exist.
    data : the whole content.
    fsync : flush to disk before the rename (off only for tests and benchmarks).
    what : what the file is, for the error message ("calibration", "manifest", ...).
    """
    path = Path(path)
    tmp = temp_path(path)
    with _removed_on_failure(tmp, path, what=what):
        fd = _open_new(tmp)
        try:
            view = memoryview(data).cast("B")
            while view:
                view = view[os.write(fd, view):]
            if fsync:
                os.fsync(fd)
        finally:
            os.close(fd)
        _commit(tmp, path, fsync=fsync)
    return path


def write_text(path, text: str, *, fsync: bool = True, what: str = "") -> Path:
    """Write ``text`` as UTF-8 to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"), fsync=fsync, what=what)


def dumps_json(data, *, indent: int | None = 1, what: str = "document") -> str:
    """``data`` as JSON text; NaN, Infinity and non-JSON objects are a ``SacError``."""
    try:
        return json.dumps(data, indent=indent, allow_nan=False,
                          separators=None if indent is not None else (",", ":"))
    except ValueError:
        raise SacError(f"{what} holds a non-finite number (NaN or infinity); "
                       f"refusing to write it") from None
    except TypeError as exc:
        raise SacError(f"{what} holds something that is not JSON ({exc})") from None


def write_json(path, data, *, indent: int | None = 1, fsync: bool = True, what: str = "") -> Path:
    """Write ``data`` as JSON (NaN/Infinity refused before anything is written) atomically."""
    text = dumps_json(data, indent=indent, what=what or str(path))
    return write_text(path, text + "\n", fsync=fsync, what=what)


@contextlib.contextmanager
def replacing(path, *, suffix: str = TMP_SUFFIX, fsync: bool = True,
              what: str = "") -> Iterator[Path]:
    """For writers that need a file name (OpenCV, tifffile): yield a temporary path, then
    fsync it and move it over ``path`` when the block ends without an exception.

    ``suffix`` keeps the extension a library looks at (e.g. ``".tmp.tif"``).
    """
    path = Path(path)
    tmp = temp_path(path, suffix=suffix)
    with _removed_on_failure(tmp, path, what=what):
        _unlink_quietly(tmp)
        yield tmp
        if not tmp.is_file():
            raise SacError(f"could not write {str(path)!r}")
        if fsync:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _commit(tmp, path, fsync=fsync)

"""Paths named inside a document, confined to the document's folder.

A session manifest, a plan folder or a pose file names files relative to its own folder; a
name that is absolute, climbs out with ``..`` or resolves (through a symbolic link) outside
that folder is refused before anything is opened: a hostile or careless document must not make
sac read ``/etc`` or another user's files.
"""

from __future__ import annotations

from pathlib import Path

from engine.errors import SacError


def inside(root: Path, relative: str, *, what: str, folder: str = "the session folder") -> Path:
    """``root / relative``, refusing absolute paths and paths that leave ``root``.

    Symbolic links are resolved before the check, so a link pointing out is refused too.
    ``folder`` names ``root`` in the message.
    """
    if not isinstance(relative, str) or not relative or "\x00" in relative:
        raise SacError(f"{what}: path must be a non-empty string, got {relative!r}")
    rel = Path(relative)
    if rel.is_absolute() or ".." in rel.parts or relative.startswith(("/", "\\")):
        raise SacError(f"{what}: path {relative!r} points outside {folder}")
    full = Path(root) / rel
    if not full.resolve().is_relative_to(Path(root).resolve()):
        raise SacError(f"{what}: path {relative!r} points outside {folder}")
    return full


def regular_file(path: Path, *, what: str) -> Path:
    """``path`` if it is a regular file (a symlink to one counts); a folder, FIFO or device in
    its place is a ``SacError`` (opening a FIFO would block)."""
    import stat

    try:
        mode = Path(path).stat().st_mode
    except OSError as exc:
        raise SacError(f"{what} {str(path)!r}: {exc.strerror}") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file"
        raise SacError(f"{what} {str(path)!r} is {kind}")
    return Path(path)

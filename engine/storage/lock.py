"""One writer per folder: an advisory ``fcntl`` lock on a lock file that names its holder.

A session, sweep or output folder being written holds ``.sac-lock``: ``flock(LOCK_EX |
LOCK_NB)`` on it, and the file says which process holds it (pid, host, command, since when).
A second writer (``sac acquire --resume`` while the first still runs) is refused in one line
naming the holder. The kernel drops the lock when its process dies, so after a crash (even
``kill -9``) the next writer gets it at once; the stale text is simply overwritten.
"""

from __future__ import annotations

import errno
import os
import socket
import sys
from datetime import datetime, timezone
from pathlib import Path

from engine.errors import SacError

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; a second writer is not detected there
    fcntl = None

LOCK_NAME = ".sac-lock"


def _holder_text() -> str:
    command = " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))
    since = datetime.now(timezone.utc).isoformat(timespec="seconds")
    return f"pid {os.getpid()} on {socket.gethostname()} since {since}: {command}"[:500]


class FolderLock:
    """The lock of one folder; ``acquire()`` or use as a context manager.

    Parameters
    ----------
    folder : the folder written (it must exist).
    what : "session", "sweep", "output folder": names the folder in the refusal.
    """

    def __init__(self, folder, *, what: str = "folder"):
        self.folder = Path(folder)
        self.what = what
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> "FolderLock":
        if self._fd is not None:
            return self
        path = self.folder / LOCK_NAME
        for _ in range(3):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
            except OSError as exc:
                raise SacError(f"cannot lock {self.what} {str(self.folder)!r}: "
                               f"{exc.strerror or exc}") from None
            if fcntl is None:
                self._fd = fd
                return self
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = _read(fd)
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise SacError(f"cannot lock {self.what} {str(self.folder)!r}: "
                                   f"{exc.strerror or exc}") from None
                raise SacError(f"{self.what} {str(self.folder)!r} is being written by another "
                               f"process ({holder or 'unknown'}); wait for it to finish or stop "
                               f"it, then run the command again") from None
            # The holder may have removed the file between our open and flock: then we hold
            # a lock on a name nobody else sees; try again on the current file.
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except OSError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.pwrite(fd, (_holder_text() + "\n").encode("utf-8", "replace"), 0)
                self._fd = fd
                return self
            os.close(fd)
        raise SacError(f"cannot lock {self.what} {str(self.folder)!r}: the lock file keeps changing")

    def moved_to(self, folder) -> None:
        """The locked folder was renamed (the lock file, and the lock, went with it)."""
        self.folder = Path(folder)

    def release(self) -> None:
        """Remove the lock file and drop the lock (nothing is left in the folder)."""
        if self._fd is None:
            return
        try:
            os.unlink(self.folder / LOCK_NAME)
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _read(fd: int) -> str:
    try:
        return os.pread(fd, 500, 0).decode("utf-8", "replace").strip()
    except OSError:
        return ""

"""Sane limits and the memory and disk checks made before anything is allocated or created.

A size, trial count or duration that would need more memory or disk than the machine has, or
run for days, is refused up front with the estimate in the message, instead of failing after
minutes of work (or filling the disk). The limits are far beyond any real rig: a sensor of
16384 px a side, 65536 trials.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

from engine.errors import SacError
from engine.storage.json_reader import human_bytes

MAX_SIDE_PX = 16384          # one side of a projector, camera or reference image
MAX_IMAGE_PX = 120_000_000   # pixels of one image (a 100 Mpx sensor fits)
MAX_TRIALS = 65536
MAX_SETTLE_S = 60.0
MAX_TIMEOUT_S = 3600.0
MAX_RETRIES = 100            # retakes of one frame, each waiting up to its timeout
MAX_RUN_S = 7 * 24 * 3600.0  # an acquisition that would wait longer than a week is a typo
MAX_LENGTH_MM = 1.0e5        # 100 m: any distance or size in a rig or scene
MAX_CALIBRATION_DEPTHS = 16  # further screen/board stations; the default has 2, each ~60 frames


def check_number(value, *, name: str, unit: str = "", low: float | None = None,
                 high: float | None = None, positive: bool = False, integer: bool = False):
    """``value`` if it is a finite number within bounds, else one ``SacError`` naming ``name``.

    Parameters
    ----------
    value : the number to check (bools are refused).
    name : the option or field, as the user wrote it (``--settle-s``, ``projector.power``).
    unit : appended to the bounds in the message ("s", "mm", "px").
    low, high : inclusive bounds; ``positive`` demands > 0.
    integer : demand an integer.
    """
    unit_s = f" {unit}" if unit else ""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            integer and not float(value).is_integer()):
        raise SacError(f"{name} must be {kind}{unit_s and ' of' + unit_s}, got {value!r}")
    if not math.isfinite(value):
        raise SacError(f"{name} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise SacError(f"{name} must be > 0{unit_s}, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        lo = ("(0" if positive else "[-inf") if low is None else f"[{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise SacError(f"{name} must be within {lo}, {hi}]{unit_s}, got {value!r}")
    return int(value) if integer else value


def check_image_shape(shape_rc, *, name: str, count: int = 1) -> tuple[int, int]:
    """Refuse an image shape (rows, cols) that is not positive or beyond the size limits."""
    rows, cols = (int(v) for v in shape_rc)
    if rows < 1 or cols < 1 or max(rows, cols) > MAX_SIDE_PX:
        raise SacError(f"{name} {rows}x{cols} px must have sides within [1, {MAX_SIDE_PX}] px")
    if rows * cols * count > MAX_IMAGE_PX:
        raise SacError(f"{name} {rows}x{cols} px{f' x {count}' if count > 1 else ''} has "
                       f"{rows * cols * count / 1e6:.0f} Mpx, more than the {MAX_IMAGE_PX / 1e6:.0f} "
                       f"Mpx sac handles")
    return rows, cols


def available_memory_bytes() -> int | None:
    """Memory the process can still get (``MemAvailable``), or None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(nbytes: float, *, what: str, share: float = 0.8) -> None:
    """Refuse a computation that needs ``nbytes`` when less than that is available."""
    free = available_memory_bytes()
    if free is not None and nbytes > share * free:
        raise SacError(f"{what} needs about {human_bytes(nbytes)} of memory, but only "
                       f"{human_bytes(free)} is available")


def _existing_parent(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_disk(folder, nbytes: float, *, what: str, reserve_bytes: int = 64 * 2**20) -> None:
    """Refuse writing ``nbytes`` into ``folder`` (or where it will be created) when the disk
    holding it has less free space than that plus ``reserve_bytes``."""
    try:
        free = shutil.disk_usage(_existing_parent(Path(folder))).free
    except OSError:
        return
    if nbytes + reserve_bytes > free:
        raise SacError(f"{what} needs about {human_bytes(nbytes)} on disk, but {str(folder)!r} "
                       f"has only {human_bytes(free)} free")


def check_duration(seconds: float, *, what: str) -> None:
    """Refuse a run that would take longer than ``MAX_RUN_S`` just in waits."""
    if seconds > MAX_RUN_S:
        raise SacError(f"{what} would take at least {seconds / 86400:.1f} days; "
                       f"lower the trials or the waits")


def check_numbers(values, *, name: str, unit: str = "", low: float | None = None,
                  high: float | None = None, positive: bool = False, min_count: int = 1,
                  max_count: int = 1000, distinct: bool = False) -> list[float]:
    """A list of finite numbers within bounds, ``min_count..max_count`` long (``distinct``: no
    value twice), else one ``SacError`` naming ``name`` (the option or field)."""
    values = list(values)
    if not min_count <= len(values) <= max_count:
        raise SacError(f"{name} needs {min_count} to {max_count} values, got {len(values)}")
    out = [float(check_number(v, name=name, unit=unit, low=low, high=high, positive=positive))
           for v in values]
    if distinct and len(set(out)) != len(out):
        twice = next(v for v in out if out.count(v) > 1)
        raise SacError(f"{name} lists {twice:g}{unit and ' ' + unit} twice")
    return out

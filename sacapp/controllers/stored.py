"""What controllers keep in ``QSettings`` beyond plain values: an image pane's locked levels."""

from __future__ import annotations

import json

from sacapp import imaging


def restore_levels(settings, view, key: str) -> None:
    """The levels the operator had locked on ``view`` (kept under ``key``), locked again."""
    try:
        imaging.set_levels(view, json.loads(str(settings.value(key, "null"))))
    except ValueError:
        pass


def save_levels(settings, view, key: str) -> None:
    """Only levels the operator locked are kept; the others follow each new image."""
    if view.locked and view.levels() is not None:
        settings.setValue(key, json.dumps(view.levels()))
    else:
        settings.remove(key)

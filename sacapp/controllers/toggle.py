"""The Start/Stop toggle of a stream (live mode, live confocal): one button, checked while
the stream runs."""

from __future__ import annotations


def toggle_stream(on: bool, button, status, *, labels: tuple[str, str], start, stop,
                  stopped: str):
    """The button was toggled ``on`` or off: label it (``labels`` = (off, on) texts), then
    ``start()`` or ``stop()`` the stream (``status`` then says ``stopped``). A ``start`` that
    returns None (refused, its message shown) unchecks the button. Returns what ``start``
    returned (None when stopping)."""
    button.setText(labels[bool(on)])
    if not on:
        stop()
        status.setText(stopped)
        return None
    started = start()
    if started is None:
        button.setChecked(False)
    return started

"""Drawing on the window's tick: at most one large image per tick, so each event-loop turn
stays short while an acquisition's threads want the GIL (``bench/bench_gui.py``)."""

from __future__ import annotations

from contextlib import contextmanager

from sacapp import imaging


class DrawQueue:
    """The newest image waiting for each view, drawn one a tick.

    ``queue(view, image)`` keeps only the newest image per view; ``draw(view, image)`` draws
    at once (the operator's own action) unless the queue is deferring (``deferred()``: new
    products redraw several views) or ``busy()`` says an acquisition runs.
    """

    def __init__(self, busy=lambda: False):
        self.busy = busy
        self._pending: dict = {}  # view -> (callable giving its newest image, drawing function)
        self._deferring = False

    @property
    def empty(self) -> bool:
        return not self._pending

    def queue(self, view, image=None, *, make=None, show=imaging.show) -> None:
        """Draw ``image`` (or ``make()``'s, made when drawn) in ``view`` on a coming tick;
        ``show(view, image)`` draws it."""
        self._pending[view] = (make or (lambda: image), show)

    def draw(self, view, image) -> None:
        """Draw now, or on a coming tick while deferring or busy."""
        if self._deferring or self.busy():
            self.queue(view, image)
        else:
            self._pending.pop(view, None)
            imaging.show(view, image)

    @contextmanager
    def deferred(self):
        """Every ``draw`` inside waits for a tick."""
        self._deferring = True
        try:
            yield
        finally:
            self._deferring = False

    def draw_one(self) -> None:
        """Draw the oldest waiting view's newest image (the tick's one large paint)."""
        if self._pending:
            view = next(iter(self._pending))
            make, show = self._pending.pop(view)
            show(view, make())

"""The window's draw queue (``sacapp.controllers.draw``): one large image a tick, the newest
per view, drawn at once only when nothing defers it."""

from sacapp.controllers.draw import DrawQueue


def test_one_image_a_tick_the_newest_per_view_oldest_view_first():
    drawn = []

    def show(view, image):
        drawn.append((view, image))

    busy = [False]
    queue = DrawQueue(busy=lambda: busy[0])
    queue.queue("camera", 1, show=show)
    queue.queue("views", 2, show=show)
    queue.queue("camera", 3, show=show)  # replaces 1, keeps the camera's place
    queue.draw_one()
    assert drawn == [("camera", 3)] and not queue.empty
    queue.draw_one()
    queue.draw_one()  # nothing left: nothing drawn
    assert drawn == [("camera", 3), ("views", 2)] and queue.empty
    made = []
    queue.queue("camera", make=lambda: made.append(1) or 4, show=show)
    assert not made  # made when drawn, not when queued
    queue.draw_one()
    assert made == [1] and drawn[-1] == ("camera", 4)


def test_draw_waits_for_a_tick_while_deferred_or_busy(monkeypatch):
    shown = []
    monkeypatch.setattr("sacapp.imaging.show", lambda view, image: shown.append((view, image)))
    busy = [False]
    queue = DrawQueue(busy=lambda: busy[0])
    with queue.deferred():
        queue.draw("result", 1)
    busy[0] = True
    queue.draw("focus", 2)
    assert not shown and not queue.empty
    busy[0] = False
    queue.draw("result", 5)  # now: at once, and the queued older image is dropped
    assert shown == [("result", 5)]

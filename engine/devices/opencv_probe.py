"""Which OpenCV camera indices are really there: opened, and giving a frame.

OpenCV has no device list: an index is a camera only if ``VideoCapture(index)`` opens and
``read()`` returns a frame. Each index is tried on its own daemon thread and the whole probe
waits at most ``timeout_s`` (some drivers block for seconds on an absent or busy device; a
thread still blocked then is left to finish on its own and its index reported as timed out).
On Linux an index without ``/dev/videoN`` is skipped without asking OpenCV, which would print
a warning per absent device.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import cv2


def _probe_one(index: int, factory, backend: int, box: dict) -> None:
    cap = None
    try:
        cap = factory(index, backend)
        if not cap.isOpened():
            box["problem"] = "does not open"
            return
        ok, frame = cap.read()
        if not ok or frame is None:
            box["problem"] = "opens but gives no frame"
            return
        box["shape"] = tuple(int(n) for n in frame.shape)
        box["dtype"] = str(frame.dtype)
    except Exception as exc:  # a driver error is a probe result, not a crash
        box["problem"] = f"{type(exc).__name__}: {exc}"
    finally:
        if cap is not None:
            try:
                cap.release()
            except Exception:
                pass


def probe_opencv_cameras(indices=range(4), *, timeout_s: float = 3.0, backend: int = cv2.CAP_ANY,
                         capture_factory=None) -> list[dict]:
    """Try each camera index; one dict per index tried, in order.

    Returns
    -------
    ``[{"index": i, "ok": bool, "shape": (rows, cols[, 3]) when ok, "dtype": ..., "problem":
    why not when not ok}]``; indices skipped for a missing ``/dev/videoN`` are left out.
    ``capture_factory`` (``(index, backend) -> VideoCapture``-like) lets tests stand in.
    """
    factory = capture_factory or cv2.VideoCapture
    wanted = [int(i) for i in indices]
    if capture_factory is None and sys.platform.startswith("linux"):
        wanted = [i for i in wanted if os.path.exists(f"/dev/video{i}")]
    boxes = {i: {} for i in wanted}
    threads = [threading.Thread(target=_probe_one, args=(i, factory, backend, boxes[i]),
                                name=f"opencv-probe-{i}", daemon=True) for i in wanted]
    for t in threads:
        t.start()
    deadline = time.monotonic() + float(timeout_s)
    for t in threads:
        t.join(max(deadline - time.monotonic(), 0.0))
    out = []
    for i, t in zip(wanted, threads):
        box = dict(boxes[i])
        if t.is_alive():
            box = {"problem": f"no answer within {timeout_s:g} s"}
        out.append({"index": i, "ok": "shape" in box, **box})
    return out

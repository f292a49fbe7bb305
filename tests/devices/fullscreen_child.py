"""Run inside Xvfb by test_fullscreen.py: open the projector window, show frames, screenshot.

argv[1] is a JSON job; one JSON line per result goes to stdout. Kept in a subprocess so the
rest of the suite keeps Qt's offscreen platform.
"""

import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from xvfb_screens import grab  # noqa: E402

from engine.devices.fullscreen import (FullscreenProjector, available_screens,  # noqa: E402
                                       serve_until)
from engine.errors import SacError  # noqa: E402

ID_BITS, ID_CELL_PX = 8, 16


def frame_with_id(rng, shape, dtype, frame_id):
    """A random frame with the frame id in a row of black/white squares at the top left."""
    frame = rng.integers(0, np.iinfo(dtype).max + 1, shape, dtype=dtype)
    for bit in range(ID_BITS):
        on = (frame_id >> bit) & 1
        frame[0, :ID_CELL_PX, bit * ID_CELL_PX:(bit + 1) * ID_CELL_PX] = on * np.iinfo(dtype).max
    return frame


def decode_id(shot_rgb):
    grey = shot_rgb[..., 1].astype(float)
    centre = ID_CELL_PX // 2
    return sum(int(grey[centre, bit * ID_CELL_PX + centre] > 127) << bit for bit in range(ID_BITS))


def expected_rgb(frame_rc):
    if frame_rc.ndim == 3:
        return frame_rc
    if frame_rc.dtype == np.uint16:  # the display shows 8 bits
        frame_rc = ((frame_rc.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    return np.repeat(frame_rc[..., None], 3, axis=2)


def run_frames(job, proj, out):
    rng = np.random.default_rng(job.get("seed", 0))
    shape = (1, *job["shape_rc"]) + ((3,) if job.get("colour") else ())
    dtype = np.dtype(job.get("dtype", "uint8"))
    for i in range(job["frames"]):
        frame_id = 100 + i
        frame = frame_with_id(rng, shape, dtype, frame_id)
        t0 = time.monotonic()
        presented = proj.show(frame, frame_id=frame_id)
        t1 = time.monotonic()
        want = expected_rgb(frame[0])
        for attempt in range(1, 4):  # the server may lag behind the swap by a moment
            shot = grab(job["display"], tuple(job["rect"]))
            bad = int(np.any(shot != want, axis=-1).sum())
            if bad == 0:
                break
            time.sleep(0.2)
        out({"frame_id": presented.frame_id, "mismatched_px": bad, "attempts": attempt,
             "decoded_id": decode_id(shot), "presented_s": presented.timestamp_s,
             "show_started_s": t0, "show_returned_s": t1,
             "max_abs_diff": int(np.abs(shot.astype(int) - want).max())})


def main():
    job = json.loads(sys.argv[1])
    lines = []

    def out(record):
        lines.append(record)
        print(json.dumps(record), flush=True)

    if job["mode"] == "errors":
        out({"screens": available_screens()})
        for name, shape_rc in job["attempts"]:
            try:
                FullscreenProjector(name, frame_shape=(1, *shape_rc)).open()
                out({"opened": name})
            except SacError as exc:
                out({"refused": str(exc)})
        return
    if job["mode"] == "unserved":  # a worker shows while the GUI thread is busy elsewhere
        from engine.base.ports import DeviceError
        proj = FullscreenProjector(job["screen"], frame_shape=(1, *job["shape_rc"]),
                                   present_timeout_s=0.5)
        proj.open()
        result = {}

        def worker():
            t0 = time.monotonic()
            try:
                proj.show(np.zeros((1, *job["shape_rc"]), np.uint8), frame_id=1)
                result["shown"] = True
            except DeviceError as exc:
                result["error"], result["waited_s"] = str(exc), time.monotonic() - t0
        thread = threading.Thread(target=worker)
        thread.start()
        thread.join()  # the GUI thread does not serve events meanwhile
        out(result)
        return
    proj = FullscreenProjector(job["screen"], frame_shape=(1, *job["shape_rc"]) +
                               ((3,) if job.get("colour") else ()),
                               frame_dtype=job.get("dtype", "uint8"),
                               backend=job.get("backend", "auto"))
    if job["mode"] == "pump":  # standalone: no application yet, show() pumps events
        try:
            proj.open()
        except SacError as exc:
            out({"refused": str(exc)})
            return
        out({"backend": proj.backend_used, "dpr": proj.device_pixel_ratio,
             "swap_interval": proj.swap_interval})
        run_frames(job, proj, out)
        proj.close()
    elif job["mode"] == "serve":  # sac acquire: sequencer on a worker, main thread serves
        proj.open()
        out({"backend": proj.backend_used, "dpr": proj.device_pixel_ratio,
             "gui_thread": threading.get_ident()})
        done = threading.Event()

        def worker():
            try:
                out({"worker_thread": threading.get_ident()})
                run_frames(job, proj, out)
            finally:
                done.set()
        threading.Thread(target=worker, daemon=True).start()
        out({"served": serve_until(done, timeout_s=60)})
        proj.close()
    else:  # inside a GUI: the main thread runs the event loop, a worker calls show()
        from PySide6.QtWidgets import QApplication
        app = QApplication([])
        gui_thread = threading.get_ident()

        def worker():  # like the sequencer's start(): open and show from its own thread
            try:
                proj.open()
                out({"backend": proj.backend_used, "dpr": proj.device_pixel_ratio,
                     "gui_thread": gui_thread})
                out({"worker_thread": threading.get_ident()})
                run_frames(job, proj, out)
            finally:
                app.exit(0)  # thread-safe: posts to the GUI thread
        threading.Thread(target=worker, daemon=True).start()
        app.exec()
        proj.close()


if __name__ == "__main__":
    main()

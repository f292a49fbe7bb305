"""CPU of the GUI live confocal's two workers, headless: one trial and one image, as the Live
confocal tab makes them (demo rig, 16 permuted patterns, class sums, window 32, differential,
no SAP, margins filled), from one recorded cycle replayed by reference.

    python bench/bench_live_worker.py [images=30] [trials=60]

Printed: CPU ms per trial (``LiveSession.step``) and per image (``rectified`` +
``images_from_rectified`` + ``filled``), process CPU (OpenCV's pool included), with the CPU
model and the load. Before/after a change: run it on both checkouts in alternation, e.g.
``git -C /work/main archive 84946c1 | tar -x -C /tmp/old`` and
``PYTHONPATH=/tmp/old python bench/bench_live_worker.py`` (CPU time: the load only adds waiting,
mostly).
"""

from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from timing import cpu_model, load_average  # noqa: E402  (bench/timing.py)


def main(images: int = 30, trials: int = 60) -> None:
    import numpy as np

    import engine
    try:
        from engine.devices.simulated import SimulatedRig as Ports   # checkouts before 0b1c1fa
    except ImportError:
        from engine.devices.simulated import SimulatedBench as Ports
    from engine.live.images import images_from_rectified, sa_views_needed
    from engine.live.session import LiveSession
    from engine.patterns.sequence import generate
    from engine.pipeline.products import filled

    ports = Ports("demo", "soldier")
    cal = ports.calibration_truth()
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=16, tile_px=16, margin_px=2)
    ports.projector.open()
    ports.camera.open()
    recorder = LiveSession(cal, patterns, lambda *a, **k: None, window=32)
    recorded = []
    for p in range(len(patterns)):   # one cycle, as the tab records it
        ports.projector.show(recorder.projector_frame(p), frame_id=p)
        recorded.append(ports.camera.capture().image)
    ports.camera.close()   # the simulated bench's own threads must not count below
    ports.projector.close()
    ports.close()
    session = LiveSession(cal, patterns, lambda frame, *, trial, time_s: recorded[trial % len(recorded)],
                          window=32, sums="class", ring=32)
    for _ in range(40):
        session.step()
    live = session.live
    wanted = sa_views_needed(live, estimator="differential", sap=False)

    def image():
        made = images_from_rectified(live.rectified(sa_views=wanted), live, estimator="differential",
                                     sap=False)
        return filled(made.confocal_sap)

    def cpu_ms(fn, count):
        fn()
        start = time.process_time()
        for _ in range(count):
            fn()
        return (time.process_time() - start) / count * 1e3

    image_ms, trial_ms = cpu_ms(image, images), cpu_ms(session.step, trials)
    frame = recorded[0]
    saturated = live.rectified(sa_views=wanted)["saturated"].mean()
    print(f"CPU: {cpu_model()}; {load_average()}; engine from {os.path.dirname(engine.__file__)}")
    print(f"demo rig, {frame.shape[-1]}x{frame.shape[-2]} {frame.dtype} frame, {len(cal.cameras)} views "
          f"of {cal.ref_shape_rc[1]}x{cal.ref_shape_rc[0]}, class sums, window 32: CPU per image "
          f"{image_ms:.2f} ms ({images} images), per trial {trial_ms:.2f} ms ({trials} trials); "
          f"saturated {100 * saturated:.2f} % of the views' pixels, frame mean "
          f"{np.mean([f.mean() for f in recorded]):.1f}")


if __name__ == "__main__":
    main(*(int(v) for v in sys.argv[1:3]))

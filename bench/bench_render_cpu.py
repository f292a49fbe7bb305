"""CPU per rendered camera frame of the simulated demo bench, by kind of projector frame.

Run: python bench/bench_render_cpu.py [--frames 20]
Prints ms of process CPU (user + sys of every thread) per frame for a Gray code on projector
0's region and the frame-id card's Gray code on the diffuse screen (what the calibration
procedure shows: one region lit, or none), and random binary frames on the blocks scene (a
confocal trial), with the CPU model and the load; and a digest of every frame rendered, so
that two checkouts can be compared for identical frames as well as for speed.
"""

import argparse
import hashlib
import time

import numpy as np

from timing import cpu_model, load_average

from engine.calib.coaxial import patch_frames
from engine.calib.graycode import gray_code_patterns
from engine.calib.procedure import layout_of_rig
from engine.calib.shots import in_frame
from engine.sim.load import make_renderer


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=20)
    n = parser.parse_args().frames
    layout = layout_of_rig("demo")
    pf = layout.projector_format
    region = layout.projector_regions[0]
    gray = in_frame(gray_code_patterns(region[2:], dtype=pf.dtype), region, pf)
    card = patch_frames(layout.frame_id["projector_rc"], frame_shape_rc=pf.shape_rc, dtype=pf.dtype)
    rng = np.random.default_rng(1)
    coded = [(rng.random(pf.array_shape) < 0.5).astype(pf.dtype) * pf.max_value for _ in range(n)]
    screen = make_renderer("demo", "screen", seed=0)
    blocks = make_renderer("demo", "blocks", seed=0)
    digest = hashlib.sha1()
    print(f"{cpu_model()}; {load_average()}")
    for name, render, frames in (
            ("Gray code on P0, screen", screen.render, [gray[i % len(gray)] for i in range(n)]),
            ("frame-id card, screen", screen.render, [card[i % len(card)][None] for i in range(n)]),
            ("random binary, blocks", blocks.render, coded)):
        render(frames[0], noise_key=0)  # warm-up: allocations, OpenCV's thread pool
        start = time.process_time()
        for i, frame in enumerate(frames):
            digest.update(render(frame, noise_key=i + 1).tobytes())
        print(f"{name:26s} {(time.process_time() - start) / n * 1e3:6.1f} ms CPU per frame", flush=True)
    print(f"frames digest {digest.hexdigest()[:16]}")


if __name__ == "__main__":
    main()

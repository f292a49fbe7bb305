"""Simulated trials per second for each rig and scene (goal: >= 10 trials/s on demo).

Run: python bench/bench_sim.py [--rigs demo,paper] [--scenes ...] [--trials 10]
Prints one line per (rig, scene): precompute time, trials/s, and the ratio of one trial to a
bare copy of the camera frame (a floor no renderer can beat).
"""

import argparse
import time

import numpy as np

from engine.resources import resource_names
from engine.sim.load import make_renderer


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--rigs", default="demo,paper")
    parser.add_argument("--scenes", default=",".join(resource_names("scenes")))
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    for rig in args.rigs.split(","):
        for scene in args.scenes.split(","):
            t0 = time.perf_counter()
            renderer = make_renderer(rig, scene)
            precompute = time.perf_counter() - t0
            fmt = renderer.rig.projector_format
            rng = np.random.default_rng(0)
            frames = [(rng.random(fmt.array_shape) < 0.5).astype(fmt.dtype) * fmt.max_value for _ in range(3)]
            renderer.render(frames[0])
            t0 = time.perf_counter()
            for t in range(args.trials):
                image = renderer.render(frames[t % 3], noise_key=t)
            per_trial = (time.perf_counter() - t0) / args.trials
            t0 = time.perf_counter()
            for _ in range(args.trials):
                image.copy()
            copy = (time.perf_counter() - t0) / args.trials
            print(f"{rig:6s} {scene:8s} precompute {precompute:6.2f} s  {1 / per_trial:6.1f} trials/s  "
                  f"({per_trial * 1e3:6.1f} ms/trial, {per_trial / copy:7.0f}x a frame copy)", flush=True)


if __name__ == "__main__":
    main()

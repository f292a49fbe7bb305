"""Speed of pattern generation and projector-frame composition, as ratios in one run.

1. Composing one physical frame for the ``paper`` rig (16 mirrors, one 1024x768 projector,
   true geometry through ``calibration_from_truth``) from a binary reference pattern, against
   the 16 bare ``cv2.warpPerspective`` calls it needs (goal <= 1.2x); the same for a refocused
   frame and for a float matte (linear sampling), and for a hand-made 4x4 rig with random mild
   homographies.
2. Generating 64 sinuous patterns at 512x512, against the 64 bare Gaussian blurs inside them.
3. Records (not timings): the number of tiles lit in fewer than 4 of 16 trials over 200 seeds
   of pseudo-random tiling (1000 tiles, fill 1/2) against Binomial(1000, P(Binom(16, .5) < 4)),
   and the mean tile correlation of pseudo-random vs randomly permuted tiling.

Run: /tmp/venv/bin/python bench/bench_patterns.py
"""

from __future__ import annotations

import os
import time
from math import comb

import cv2
import numpy as np

from timing import best_ms, interleaved_ms  # noqa: E402  (bench/timing.py)

from engine.patterns import generate
from engine.patterns.metrics import metrics, tiles_below
from engine.projection import compose_projector_frame
from engine.recon.handmade import grid_calibration
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.truth import calibration_from_truth


def bare_warps(src: np.ndarray, calibration, *, flags: int, depth_mm: float = 0.0):
    """The warps a frame needs and nothing else: one region-sized cv2.warpPerspective per
    virtual projector, homographies precomputed, outputs preallocated and reused (the
    strictest baseline: no frame, no page faults, no checks)."""
    jobs = [(d.region_from_ref(), (d.region_rc[3], d.region_rc[2]), np.zeros(d.region_rc[2:], src.dtype))
            for d in calibration.at_depth(depth_mm).projectors]

    def run():
        for H, size, dst in jobs:
            cv2.warpPerspective(src, H, size, dst=dst, flags=flags)
    return run


def compose_section(name: str, cal) -> None:
    lit, _ = generate("sinuous", shape_rc=cal.ref_shape_rc, tile_px=16, seed=1).trial(0)
    matte = cv2.GaussianBlur(lit.astype(np.float32), (0, 0), 4.0)
    src_u8 = lit.view(np.uint8) * np.uint8(255)
    matte_u8 = np.rint(matte * 255).astype(np.uint8)
    out = np.zeros(cal.projector_format.array_shape, cal.projector_format.dtype)
    rows = [("binary, nearest", lambda: compose_projector_frame(lit, cal),
             bare_warps(src_u8, cal, flags=cv2.INTER_NEAREST)),
            ("binary, nearest, out=", lambda: compose_projector_frame(lit, cal, out=out),
             bare_warps(src_u8, cal, flags=cv2.INTER_NEAREST)),
            ("binary, refocused 20 mm", lambda: compose_projector_frame(lit, cal.at_depth(20.0)),
             bare_warps(src_u8, cal, flags=cv2.INTER_NEAREST, depth_mm=20.0)),
            ("matte, linear", lambda: compose_projector_frame(matte, cal),
             bare_warps(matte_u8, cal, flags=cv2.INTER_LINEAR))]
    fmt = cal.projector_format
    print(f"\n1. compose one frame: {name} ({len(cal.projectors)} virtual projectors, "
          f"{fmt.shape_rc[1]}x{fmt.shape_rc[0]} {fmt.dtype}, reference {cal.ref_shape_rc[1]}x"
          f"{cal.ref_shape_rc[0]})")
    for label, composed, bare in rows:
        times = interleaved_ms({"compose": composed, "bare": bare}, 25, number=10)
        t_compose, t_bare = times["compose"], times["bare"]
        print(f"   {label:<26} compose {t_compose:6.3f} ms   bare warps {t_bare:6.3f} ms   "
              f"ratio {t_compose / t_bare:4.2f}x (goal <= 1.2x)")


def sinuous_section() -> None:
    seq = generate("sinuous", shape_rc=(512, 512), trials=64, tile_px=16, margin_px=2, seed=3)
    noise = np.random.default_rng(0).random((512, 512)).astype(np.float32)

    def all_patterns():
        for t in range(len(seq)):
            seq.trial(t)

    def bare_blurs():
        for _ in range(64):
            cv2.GaussianBlur(noise, (0, 0), 8.0, borderType=cv2.BORDER_REFLECT)

    t_gen, t_blur = best_ms(all_patterns, repeat=3, number=1), best_ms(bare_blurs, repeat=3, number=1)
    print(f"\n2. 64 sinuous patterns 512x512 (tile 16, margin 2): {t_gen:7.1f} ms "
          f"({t_gen / 64:5.2f} ms each); 64 bare Gaussian blurs {t_blur:6.1f} ms; "
          f"ratio {t_gen / t_blur:4.1f}x")


def records_section() -> None:
    p = sum(comb(16, k) for k in range(4)) / 2 ** 16
    counts = np.array([tiles_below(generate("pseudo-random", shape_rc=(250, 400), tile_px=10,
                                            trials=16, seed=s).tile_matrix().sum(axis=0), 4)
                       for s in range(200)])
    print(f"\n3. pseudo-random, 16 trials, 1000 tiles, fill 1/2: tiles lit in < 4 trials over "
          f"200 seeds: mean {counts.mean():.2f} (binomial {1000 * p:.2f}), variance "
          f"{counts.var(ddof=1):.2f} (binomial {1000 * p * (1 - p):.2f})")
    print("   count   seeds  binomial")
    for lo, hi in ((0, 5), (6, 8), (9, 10), (11, 12), (13, 15), (16, 99)):
        pmf = sum(comb(1000, k) * p ** k * (1 - p) ** (1000 - k) for k in range(lo, hi + 1))
        seen = int(((counts >= lo) & (counts <= hi)).sum())
        print(f"   {lo:2d}-{hi:<3d}  {seen:5d}  {200 * pmf:8.1f}")
    for family in ("pseudo-random", "permuted"):
        values = []
        start = time.perf_counter()
        for seed in range(5):
            m = metrics(generate(family, shape_rc=(250, 400), tile_px=10, trials=16, seed=seed))
            values.append((m.tile_corr_mean, m.tile_corr_max, m.tile_counts.min(), m.tile_counts.max()))
        v = np.array(values)
        print(f"   {family:<14} mean |r| {v[:, 0].mean():.4f} (5 seeds, sd {v[:, 0].std():.4f}), "
              f"max |r| {v[:, 1].max():.2f}, tile counts {int(v[:, 2].min())}..{int(v[:, 3].max())}"
              f"   [{(time.perf_counter() - start) / 5 * 1e3:.0f} ms per sequence + metrics]")


def main() -> None:
    # One OpenCV thread: the ratio measures our overhead, and a shared 2-core machine makes
    # multi-threaded timings swing far more than single-threaded ones.
    cv2.setNumThreads(1)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread(s); load average "
          f"{os.getloadavg()[0]:.1f} (ratios are unreliable when it exceeds the core count)")
    compose_section("paper rig, true geometry", calibration_from_truth(build_rig(load_rig("paper"))))
    compose_section("hand-made 4x4 rig, random mild homographies", grid_calibration(seed=5))
    sinuous_section()
    records_section()


if __name__ == "__main__":
    main()

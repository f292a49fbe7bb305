"""Speed of the full-frame Gray-code decoder against OpenCV's per-pixel getProjPixel.

Data: the 40 real Gray-code captures of ``procam-graycode-kamino410`` (1024x768 projector,
1280x1024 camera) from ../shared/data; if absent, a synthetic warp of the patterns.

Prints, measured in one run on the same data:
1. the full-frame numpy decode time of 40 patterns at 1280x1024 (goal <= 0.2 s, best of 5);
2. OpenCV's getProjPixel time per pixel on a random sample, extrapolated to the frame, and
   the ratio of the two;
3. agreement on the sample: same validity decision, and same (col, row) on every pixel both
   decode.

Run: /tmp/venv/bin/python bench/bench_graycode.py
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from engine.calib.graycode import decode_gray_code, gray_code_patterns, opencv_proj_pixels

PROJ_RC = (768, 1024)
DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "procam-graycode-kamino410"


def captures() -> tuple[np.ndarray, str]:
    files = sorted((DATA / "capture_0").glob("graycode_*.png"))
    if len(files) == 42:
        return np.stack([cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files[:40]]), "kamino410 real"
    patterns = gray_code_patterns(PROJ_RC)[:40]
    H = np.array([[1.15, 0.05, 40.0], [0.02, 1.2, 30.0], [1e-5, 2e-5, 1.0]])
    return np.stack([cv2.warpPerspective(p, H, (1280, 1024)) for p in patterns]), "synthetic warp"


def main() -> None:
    stack, source = captures()
    print(f"data: {source}, {stack.shape[0]} captures of {stack.shape[2]}x{stack.shape[1]}")
    times = []
    for _ in range(5):
        start = time.perf_counter()
        code = decode_gray_code(stack, proj_shape_rc=PROJ_RC)
        times.append(time.perf_counter() - start)
    full_s = min(times)
    print(f"full-frame decode: {full_s:.3f} s (goal <= 0.2 s: {'met' if full_s <= 0.2 else 'NOT met'}), "
          f"{code.valid_fraction:.1%} of pixels decoded")
    rng = np.random.default_rng(0)
    n = 20000
    pixels = np.stack([rng.integers(0, stack.shape[1], n), rng.integers(0, stack.shape[2], n)], axis=1)
    start = time.perf_counter()
    ref, ok = opencv_proj_pixels(stack, pixels, proj_shape_rc=PROJ_RC)
    per_px = (time.perf_counter() - start) / n
    frame_px = stack.shape[1] * stack.shape[2]
    print(f"getProjPixel: {per_px * 1e6:.2f} us per pixel -> {per_px * frame_px:.2f} s per frame "
          f"(extrapolated from {n} pixels)")
    print(f"ratio full-frame / per-pixel (whole frame): {full_s / (per_px * frame_px):.4f} "
          f"(speed-up x{per_px * frame_px / full_s:.0f})")
    mine = code.valid[pixels[:, 0], pixels[:, 1]]
    both = mine & ok
    same = (code.col_map[pixels[both, 0], pixels[both, 1]] == ref[both, 0]) & \
           (code.row_map[pixels[both, 0], pixels[both, 1]] == ref[both, 1])
    print(f"agreement: validity equal on {np.mean(mine == ok):.2%} of {n} sampled pixels; "
          f"{both.sum()} decoded by both, identical (col, row) on {same.mean():.2%}")


if __name__ == "__main__":
    main()

"""`sac refocus` per depth against a plain warp-and-average loop of the same views (issue 20.8).

Both refocus the 30 AOS F0 views (512 x 512, uint8) onto the same grid at the same depths with
the same homographies (``Calibration.at_depth``). The plain loop is what one writes by hand:
each view warped once (float32, NaN outside), NaNs counted and summed. ``refocus_stack`` takes
each view's validity from its homography (per-row spans) and streams the mean. Measured in
turns in one run (best of the rounds, ``timing.interleaved_ms``); the ratio is what matters.

    PYTHONPATH=. python bench/bench_refocus_speed.py [--depths 8] [--rounds 5]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
DATA = SHARED_DATA / "aos-f0-forest"
FOV_DEG = 50.815436217896945


def plain_loop(frames32: np.ndarray, calibration, depths_mm) -> np.ndarray:
    """(K, rows, cols) means of the views warped by each depth's homographies, by hand."""
    rows, cols = calibration.ref_shape_rc
    pages = np.empty((len(depths_mm), rows, cols), np.float32)
    for j, depth in enumerate(depths_mm):
        at = calibration.at_depth(float(depth))
        total = np.zeros((rows, cols), np.float32)
        count = np.zeros((rows, cols), np.float32)
        for cam in at.cameras:
            view = cv2.warpPerspective(frames32[cam.physical_index], cam.frame_from_ref, (cols, rows),
                                       flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                       borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
            seen = ~np.isnan(view)
            total += np.where(seen, view, 0)
            count += seen
        pages[j] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return pages


def measure(depth_count: int = 8, rounds: int = 5) -> dict:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "bench"))
    from timing import cpu_model, interleaved_ms

    from engine.recon.posed import posed_calibration, refocus_stack

    calibration, frames = posed_calibration(DATA / "poses" / "poses_first30.json", DATA / "images_ldr",
                                            fov_deg=FOV_DEG, depth_count=depth_count)
    depths = np.linspace(0.0, 15000.0, depth_count)
    frames32 = frames.astype(np.float32)
    # a fresh calibration per call: at_depth keeps a few planes, neither side may reuse them
    from dataclasses import replace

    times = interleaved_ms({
        "sac": lambda: refocus_stack(frames, replace(calibration), depths),
        "plain": lambda: plain_loop(frames32, replace(calibration), depths),
    }, rounds)
    sac, plain = refocus_stack(frames, calibration, depths), plain_loop(frames32, calibration, depths)
    both = np.isfinite(sac) & np.isfinite(plain)
    return {"views": len(calibration.cameras), "grid": calibration.ref_shape_rc, "depths": depth_count,
            "sac_ms": times["sac"] / depth_count, "plain_ms": times["plain"] / depth_count,
            "ratio": times["sac"] / times["plain"], "cpu": cpu_model(),
            "max_diff": float(np.abs(sac - plain)[both].max()),
            "seen_sac": float(np.isfinite(sac).mean()), "seen_plain": float(np.isfinite(plain).mean())}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--depths", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=9)
    args = ap.parse_args()
    f = measure(args.depths, args.rounds)
    print(f"sac refocus vs a plain warp-and-average loop: {f['views']} views 512x512 uint8 -> "
          f"{f['grid'][0]}x{f['grid'][1]}, {f['depths']} depths; CPU {f['cpu']}")
    print(f"per depth: sac {f['sac_ms']:.1f} ms, plain loop {f['plain_ms']:.1f} ms, ratio {f['ratio']:.2f} "
          f"(issue 20.8: <= 1.2)")
    print(f"same images: largest difference {f['max_diff']:.2e} grey levels where both see the plane; "
          f"grid seen {f['seen_sac']:.3%} (sac) vs {f['seen_plain']:.3%} (plain; a NaN tap of weight 0 loses an edge pixel)")


if __name__ == "__main__":
    main()

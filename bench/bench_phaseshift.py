"""N-step phase-shift decoding: sub-pixel accuracy on a synthetic warp with known truth, and the
real three-phase captures of kylemcdonald's "zhang" set.

Synthetic: 1280x1024 camera pixels see projector column x = 1.37 u + 0.21 v + 5.3 through
fringes of 16 px period (N = 3, 4, 8 steps), 8-bit, albedo 0.3..1, read noise 0.8 DN; the
period index from the true integer column (what a Gray code gives). Printed: rms and 99th
percentile error in projector px, against Gray codes' own +-0.5 px quantisation (rms 0.29).
Real: the fraction of pixels with fringe modulation > 0.2 and, there, the median absolute
second difference of the unwrapped-locally phase across the fringes (rad; the noise floor).

    PYTHONPATH=. python bench/bench_phaseshift.py
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from engine.calib.phaseshift import decode_phase_shift, unwrap_with_coarse

ROOT = Path(__file__).resolve().parents[1]
# the real data beside the checkout, or where SAC_SHARED_DATA says (a checkout elsewhere)
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
DATA = SHARED_DATA / "structured-light-kylemcdonald" / "threephase_zhang"
PERIOD = 16.0


def synthetic(steps: int, *, shape=(1024, 1280), seed=0) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
    x = 1.37 * u + 0.21 * v + 5.3
    albedo = rng.uniform(0.3, 1.0, shape)
    captures = []
    for k in range(steps):
        light = 0.5 + 0.5 * np.cos(2 * np.pi * x / PERIOD - 2 * np.pi * k / steps)
        captures.append(np.clip(np.rint(250 * albedo * light + rng.normal(0, 0.8, shape)), 0, 255).astype(np.uint8))
    phase, _ = decode_phase_shift(np.stack(captures))
    err = unwrap_with_coarse(phase, np.floor(x), period_px=PERIOD) - x
    return float(np.sqrt(np.mean(err ** 2))), float(np.percentile(np.abs(err), 99))


def real() -> tuple[float, float]:
    caps = np.stack([cv2.imread(str(DATA / f"phase{k}.png"), cv2.IMREAD_GRAYSCALE) for k in (1, 2, 3)])
    phase, modulation = decode_phase_shift(caps)
    good = modulation > 0.2
    # wrapped differences across the image columns and rows: the fringe direction is unknown,
    # so take the smoother of the two second differences
    seconds = []
    for axis in (0, 1):
        d1 = np.angle(np.exp(1j * np.diff(phase, axis=axis)))
        d2 = np.abs(np.angle(np.exp(1j * np.diff(d1, axis=axis))))
        pad = [(0, 0), (0, 0)]
        pad[axis] = (1, 1)
        seconds.append(np.pad(d2, pad, constant_values=np.pi))
    second = np.minimum(*seconds)
    return float(good.mean()), float(np.median(second[good]))


def main() -> None:
    for steps in (3, 4, 8):
        rms, p99 = synthetic(steps)
        print(f"synthetic, {steps} steps, period {PERIOD:g} px: error rms {rms:.4f} px, 99th percentile "
              f"{p99:.4f} px (Gray codes alone: rms 0.289 px)")
    fraction, noise = real()
    print(f"zhang three-phase (real): {100 * fraction:.1f}% of pixels with modulation > 0.2; median |second "
          f"difference| of the phase there {noise:.4f} rad")


if __name__ == "__main__":
    main()

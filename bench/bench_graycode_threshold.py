"""Gray codes without inverse patterns (kylemcdonald mannequins): a fixed threshold vs each
pixel's own (min + max) / 2.

For each decoder and axis: the pixels decoded, and of those the fraction whose code agrees
with its 5x5 median within 2 (locally consistent), over all pixels with contrast and over the
dim ones (max below 100 of 255, which the fixed threshold of the repository's demo reads as 0).

    PYTHONPATH=. python bench/bench_graycode_threshold.py
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from engine.calib.graycode import decode_gray_per_pixel, decode_gray_threshold

ROOT = Path(__file__).resolve().parents[1]
# the real data beside the checkout, or where SAC_SHARED_DATA says (a checkout elsewhere)
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
DATA = SHARED_DATA / "structured-light-kylemcdonald" / "graycode_mannequin"
MIN_CONTRAST = 20


def consistent(code: np.ndarray, where: np.ndarray) -> np.ndarray:
    med = cv2.medianBlur(code.astype(np.uint16), 5).astype(int)
    inner = cv2.erode(where.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    return inner & (np.abs(code - med) <= 2)


def figures(images: np.ndarray) -> dict:
    out = {}
    for axis, planes in (("rows", images[0::2]), ("cols", images[1::2])):
        contrast = (planes.max(axis=0).astype(int) - planes.min(axis=0)) >= MIN_CONTRAST
        dim = contrast & (planes.max(axis=0) < 100)
        fixed = decode_gray_threshold(planes, threshold=100)
        fixed_valid = planes.max(axis=0) > 100
        own, own_valid = decode_gray_per_pixel(planes, min_contrast=MIN_CONTRAST)
        for name, code, valid in (("fixed 100", fixed, fixed_valid), ("per-pixel", own, own_valid)):
            ok = consistent(code, valid)
            out[(axis, name)] = {"decoded": int(valid.sum()), "consistent": int(ok.sum()),
                                 "consistent_of_contrast": float(ok[contrast].mean()),
                                 "consistent_of_dim": float(ok[dim].mean()), "dim": int(dim.sum())}
    return out


def main() -> None:
    images = np.stack([cv2.imread(str(DATA / f"{k}.jpg"), cv2.IMREAD_GRAYSCALE) for k in range(1, 19)])
    for (axis, name), f in figures(images).items():
        print(f"{axis} {name:>9}: {f['decoded']:6d} decoded, {f['consistent']:6d} locally consistent "
              f"({100 * f['consistent_of_contrast']:.1f}% of the {MIN_CONTRAST}+ contrast pixels, "
              f"{100 * f['consistent_of_dim']:.1f}% of the {f['dim']} dim ones)")


if __name__ == "__main__":
    main()

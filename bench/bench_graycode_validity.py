"""Gray-code validity from the captures' noise (issue 20.7), on real captures without using
their inverse patterns, checked against decoding with them.

procam-graycode-kamino410 (1280x960 camera, 1024x768 projector, every pattern with its
inverse): the positive frames alone are decoded (``decode_gray_positive``: each pixel's mid
level, every bit 2 noise standard deviations clear of it, the noise measured on the captures);
the check is the inverse-pattern decoding of the same axis (``decode_gray_code``'s rules, OpenCV's:
every |pattern - inverse| >= 5, white - black >= 40; per axis, since a pixel whose rows fail
may still decode its column). Per axis: of the accepted pixels the inverse decoding can check,
the fraction decoded right; the accepted pixels it rejects; and of its dim quartile (lowest
white - black quarter of the pixels it accepts), the fraction accepted and right.
"old": the former rule (max - min >= 10 over the positive frames).

structured-light-kylemcdonald (mannequins, no inverse patterns exist): right means agreeing
within 2 with the median of the accepted 5x5 neighbours; the dim quartile is the lowest
(max - min) quarter of the pixels with 20+ contrast.

    PYTHONPATH=. python bench/bench_graycode_validity.py
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from engine.calib.graycode import (POSITIVE_MIN_CONFIDENCE, bit_counts, decode_gray_positive,
                                   decode_gray_threshold, gray_to_binary)

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
MIN_CONFIDENCE = POSITIVE_MIN_CONFIDENCE
TRADE_OFF = (1.5, 1.75, 2.0, 2.5)


def _old_rule(planes):
    lo, hi = planes.min(axis=0), planes.max(axis=0)
    code = gray_to_binary(2 * p.astype(np.int32) > lo.astype(np.int32) + hi for p in planes)
    return code, (hi.astype(np.int32) - lo) >= 10


def procam(data: Path = None, min_confidence: float = None) -> dict:
    folder = (data or SHARED_DATA) / "procam-graycode-kamino410" / "capture_0"
    stack = np.stack([cv2.imread(str(folder / f"graycode_{k:02d}.png"), cv2.IMREAD_GRAYSCALE) for k in range(42)])
    proj = (768, 1024)
    n_col, n_row = bit_counts(proj)
    cols, rows = stack[0:2 * n_col:2], stack[2 * n_col:2 * (n_col + n_row):2]
    new = decode_gray_positive(cols, rows, min_confidence=min_confidence or MIN_CONFIDENCE)
    amp = stack[40].astype(np.int32) - stack[41]
    out = {"noise": new["noise"]}
    for axis, first, bits in (("cols", 0, n_col), ("rows", 2 * n_col, n_row)):
        planes = stack[first:first + 2 * bits:2]
        inverse = stack[first + 1:first + 2 * bits:2]
        diff = np.abs(planes.astype(np.int32) - inverse)
        truth_valid = (diff >= 5).all(axis=0) & (amp >= 40)  # decode_gray_code's default rules
        tcode = gray_to_binary(p > q for p, q in zip(planes, inverse))
        dim = truth_valid & (amp <= np.quantile(amp[truth_valid], 0.25))
        old = _old_rule(planes)
        code, _, confidence = new[axis]
        wrong = old[1] & truth_valid & (code != tcode)  # misread by the mid-level decoding
        out[(axis, "confidence")] = {"wrong": float(np.median(confidence[wrong])),
                                     "right": float(np.median(confidence[old[1] & truth_valid & (code == tcode)]))}
        for rule, (code, valid) in (("new", new[axis][:2]), ("old", old)):
            checkable = valid & truth_valid
            right = checkable & (code == tcode)
            out[(axis, rule)] = {"accepted": float(valid.mean()),
                                 "right_of_checkable": float(right.sum() / max(checkable.sum(), 1)),
                                 "inverse_rejects": float((valid & ~truth_valid).sum() / max(valid.sum(), 1)),
                                 "dim_kept": float((right & dim).sum() / dim.sum())}
    return out


def _neighbour_median(code, valid, k=5):
    """Median of the valid codes in each k x k window around every valid pixel (NaN elsewhere)."""
    pad = k // 2
    values = np.pad(np.where(valid, code, -1).astype(np.float32), pad, constant_values=-1)
    windows = np.lib.stride_tricks.sliding_window_view(values, (k, k)).reshape(*code.shape, k * k)[valid]
    windows = np.sort(np.where(windows < 0, np.inf, windows), axis=1)  # the invalid ones last
    count = np.isfinite(windows).sum(axis=1)
    rows = np.arange(len(windows))
    med = np.full(code.shape, np.nan, np.float32)
    med[valid] = 0.5 * (windows[rows, (count - 1) // 2] + windows[rows, count // 2])
    return med


def mannequins(data: Path = None) -> dict:
    folder = (data or SHARED_DATA) / "structured-light-kylemcdonald" / "graycode_mannequin"
    images = np.stack([cv2.imread(str(folder / f"{k}.jpg"), cv2.IMREAD_GRAYSCALE) for k in range(1, 19)])
    new = decode_gray_positive(images[1::2], images[0::2], min_confidence=MIN_CONFIDENCE)  # odd: columns
    out = {"noise": new["noise"]}
    for axis, planes in (("rows", images[0::2]), ("cols", images[1::2])):
        amp = planes.max(axis=0).astype(np.int32) - planes.min(axis=0)
        lit = amp >= 20
        dim = lit & (amp <= np.quantile(amp[lit], 0.25))
        fixed = (decode_gray_threshold(planes, threshold=100), planes.max(axis=0) > 100)  # the repo's demo
        for rule, (code, valid) in (("new", new[axis][:2]), ("old", _old_rule(planes)), ("fixed 100", fixed)):
            med = _neighbour_median(code, valid)
            right = valid & np.isfinite(med) & (np.abs(code - np.nan_to_num(med)) <= 2)
            out[(axis, rule)] = {"accepted": float(valid.mean()),
                                 "right_of_accepted": float(right.sum() / max(valid.sum(), 1)),
                                 "dim_kept": float((right & dim).sum() / dim.sum())}
    return out


def main() -> None:
    p = procam()
    n = p["noise"]
    print(f"procam-graycode-kamino410, positive frames only, checked by the inverse patterns; noise "
          f"variance {n.read_var:.2f} + {n.gain:.4f} x level DN^2, every bit >= {MIN_CONFIDENCE} sigma")
    for axis in ("cols", "rows"):
        for rule in ("new", "old"):
            f = p[(axis, rule)]
            print(f"  {axis} {rule}: accepted {f['accepted']:.1%} of the frame; right {f['right_of_checkable']:.2%} "
                  f"of those the inverse decoding checks; {f['inverse_rejects']:.1%} of the accepted rejected by it; "
                  f"dim quartile kept right {f['dim_kept']:.1%}")
        c = p[(axis, "confidence")]
        print(f"  {axis}: median confidence of the misread pixels {c['wrong']:.2f} sigma, of the right ones "
              f"{c['right']:.2f} sigma")
    print("  trade-off (every bit >= z sigma): z: right of the checkable / dim quartile kept, cols and rows")
    for z in TRADE_OFF:
        t = procam(min_confidence=z)
        print(f"    {z:4.2f}: " + "   ".join(f"{t[(a, 'new')]['right_of_checkable']:.2%} / {t[(a, 'new')]['dim_kept']:.1%}"
                                         for a in ("cols", "rows")))
    m = mannequins()
    n = m["noise"]
    print(f"structured-light-kylemcdonald mannequins (no inverses), right = within 2 of the accepted 5x5 "
          f"median; noise variance {n.read_var:.2f} + {n.gain:.4f} x level DN^2")
    for axis in ("cols", "rows"):
        for rule in ("new", "old", "fixed 100"):
            f = m[(axis, rule)]
            print(f"  {axis} {rule}: accepted {f['accepted']:.1%}; right {f['right_of_accepted']:.2%} of them; "
                  f"dim quartile kept right {f['dim_kept']:.1%}")


if __name__ == "__main__":
    main()

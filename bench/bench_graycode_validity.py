"""Gray-code validity from the captures' noise (issue 20.7), on real captures without using
their inverse patterns, checked against decoding with them.

The rule has no parameter fitted to captures: each bit's misread probability follows from the
noise measured on the captures (``engine.calib.gray_noise``: ``Phi(-|d| / sigma_d)``, the mid
level's own noise from the order statistics of its extremes), the code's from its bits, and the
accepted pixels are the most certain ones while their expected share of wrong codes stays
within 1 % (``GRAY_ERROR_RATE``, the issue's figure). So every capture below validates it.

procam-graycode-kamino410 (1280x960 camera, 1024x768 projector, every pattern with its
inverse; the only capture in ../shared/data with inverse patterns): the positive frames alone
are decoded (``decode_gray_positive``); the check is the inverse-pattern decoding of the same
axis (``decode_gray_code``'s rules, OpenCV's: every |pattern - inverse| >= 5, white - black >=
40; per axis, since a pixel whose rows fail may still decode its column). Per axis: of the
accepted pixels the inverse decoding can check, the fraction decoded right (and the share the
model predicts wrong); the accepted pixels it rejects; and of its dim quartile (lowest white -
black quarter of the pixels it accepts), the fraction accepted and right. "old": the former
rule (max - min >= 10 over the positive frames); "z sigma": every bit z sigma clear (the
previous rule, 1.75 chosen on these captures).

structured-light-kylemcdonald (mannequins, no inverse patterns exist): right means agreeing
within 2 with the median of the accepted 5x5 neighbours. The pixels a reference decodes are
those where the mid-level codes of both axes (no threshold) agree within 2 with their own 5x5
median *and* grow along their image axis by 1..40 codes over 4 px (a projector coordinate
changes across any surface the projector lights: the floor, lit only by light scattered from
the screen, has one smooth code per half and fails; shadows give noise and fail); the dim
quartile is the lowest (max - min) quarter of those with 20+ contrast; "right, decodable" also
asks the accepted pixel to be one of them.

    PYTHONPATH=. python bench/bench_graycode_validity.py
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from engine.calib.gray_noise import confidence_scale
from engine.calib.graycode import (GRAY_ERROR_RATE, bit_counts, decode_gray_positive,
                                   decode_gray_threshold, gray_to_binary)

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
TRADE_OFF = (1.5, 1.75, 2.0, 2.5)   # the previous rule's "every bit z sigma clear"
# a per-pixel bound instead, P_code <= 1 % for each accepted pixel: its weakest bit at least
# z_0.99 = 2.326 of sigma_d, in confidence units 2.326 x confidence_scale(20 planes) = 3.56
PER_PIXEL_1PC = 2.326 * confidence_scale(20)
RATES = (0.005, 0.01, 0.02)
SCREEN_BOTTOM_ROW = 310   # mannequins: below it the floor (and the lower mannequin's legs)


def _old_rule(planes):
    lo, hi = planes.min(axis=0), planes.max(axis=0)
    code = gray_to_binary(2 * p.astype(np.int32) > lo.astype(np.int32) + hi for p in planes)
    return code, (hi.astype(np.int32) - lo) >= 10


def procam(data: Path = None, min_confidence: float = None, error_rate: float = GRAY_ERROR_RATE) -> dict:
    folder = (data or SHARED_DATA) / "procam-graycode-kamino410" / "capture_0"
    stack = np.stack([cv2.imread(str(folder / f"graycode_{k:02d}.png"), cv2.IMREAD_GRAYSCALE) for k in range(42)])
    proj = (768, 1024)
    n_col, n_row = bit_counts(proj)
    cols, rows = stack[0:2 * n_col:2], stack[2 * n_col:2 * (n_col + n_row):2]
    new = decode_gray_positive(cols, rows, min_confidence=min_confidence, error_rate=error_rate)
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
        code, _, confidence, misread = new[axis]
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
        accepted = new[axis][1]
        out[(axis, "new")]["predicted_wrong"] = float(misread[accepted & truth_valid].mean())
        out[(axis, "new")]["predicted_wrong_accepted"] = float(misread[accepted].mean())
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


def decodable(code: np.ndarray, axis: str) -> np.ndarray:
    """Pixels whose mid-level code (no threshold) agrees within 2 with its own 5x5 median and
    grows along its image axis (columns for ``cols``) by 1..40 codes over 4 px."""
    med = _neighbour_median(code, np.ones(code.shape, bool))
    smooth = np.abs(code - med) <= 2
    grows = np.zeros(code.shape, np.float32)
    if axis == "cols":
        grows[:, 2:-2] = med[:, 4:] - med[:, :-4]
    else:
        grows[2:-2] = med[4:] - med[:-4]
    return smooth & (grows >= 1) & (grows <= 40)


def mannequins(data: Path = None) -> dict:
    folder = (data or SHARED_DATA) / "structured-light-kylemcdonald" / "graycode_mannequin"
    images = np.stack([cv2.imread(str(folder / f"{k}.jpg"), cv2.IMREAD_GRAYSCALE) for k in range(1, 19)])
    new = decode_gray_positive(images[1::2], images[0::2])  # odd: columns
    reference = decodable(new["rows"][0], "rows") & decodable(new["cols"][0], "cols")
    out = {"noise": new["noise"], "decodable": float(reference.mean())}
    for axis, planes in (("rows", images[0::2]), ("cols", images[1::2])):
        amp = planes.max(axis=0).astype(np.int32) - planes.min(axis=0)
        lit = reference & (amp >= 20)
        dim = lit & (amp <= np.quantile(amp[lit], 0.25))
        fixed = (decode_gray_threshold(planes, threshold=100), planes.max(axis=0) > 100)  # the repo's demo
        for rule, (code, valid) in (("new", new[axis][:2]), ("old", _old_rule(planes)), ("fixed 100", fixed)):
            med = _neighbour_median(code, valid)
            right = valid & np.isfinite(med) & (np.abs(code - np.nan_to_num(med)) <= 2)
            out[(axis, rule)] = {"accepted": float(valid.mean()),
                                 "right_of_accepted": float(right.sum() / max(valid.sum(), 1)),
                                 "right_decodable": float((right & reference).sum() / max(valid.sum(), 1)),
                                 "dim_kept": float((right & dim).sum() / dim.sum())}
        code, valid, confidence, misread = new[axis]
        outside = valid & ~reference
        lost = dim & ~valid
        out[(axis, "new")].update(
            predicted_wrong=float(misread[valid].mean()),
            outside_reference=float(outside.sum() / valid.sum()),
            outside_below_screen=float(np.mean(np.nonzero(outside)[0] >= SCREEN_BOTTOM_ROW)),
            dim_rejected_misread=float(np.median(misread[lost])),
            dim_rejected_confidence=float(np.median(confidence[lost])))
    return out


def main() -> None:
    p = procam()
    n = p["noise"]
    print(f"procam-graycode-kamino410, positive frames only, checked by the inverse patterns; noise "
          f"variance {n.read_var:.2f} + {n.gain:.4f} x level DN^2, expected wrong codes <= {GRAY_ERROR_RATE:.0%}")
    for axis in ("cols", "rows"):
        for rule in ("new", "old"):
            f = p[(axis, rule)]
            print(f"  {axis} {rule}: accepted {f['accepted']:.1%} of the frame; right {f['right_of_checkable']:.2%} "
                  f"of those the inverse decoding checks; {f['inverse_rejects']:.1%} of the accepted rejected by it; "
                  f"dim quartile kept right {f['dim_kept']:.1%}")
        f = p[(axis, "new")]
        print(f"  {axis} new: predicted wrong {f['predicted_wrong']:.2%} of the checkable, "
              f"{f['predicted_wrong_accepted']:.2%} of all accepted")
        c = p[(axis, "confidence")]
        print(f"  {axis}: median confidence of the misread pixels {c['wrong']:.2f} sigma, of the right ones "
              f"{c['right']:.2f} sigma")
    print("  other rules: right of the checkable / dim quartile kept, cols and rows")
    for label, kw in ([(f"expected wrong <= {r:.1%}", dict(error_rate=r)) for r in RATES]
                      + [(f"every bit >= {z:.2f} sigma", dict(min_confidence=z)) for z in TRADE_OFF]
                      + [(f"per pixel P <= 1% ({PER_PIXEL_1PC:.2f} s)", dict(min_confidence=PER_PIXEL_1PC))]):
        t = procam(**kw)
        print(f"    {label:26s}: " + "   ".join(f"{t[(a, 'new')]['right_of_checkable']:.2%} / "
                                                 f"{t[(a, 'new')]['dim_kept']:.1%}" for a in ("cols", "rows")))
    m = mannequins()
    n = m["noise"]
    print(f"structured-light-kylemcdonald mannequins (no inverses), right = within 2 of the accepted 5x5 "
          f"median; noise variance {n.read_var:.2f} + {n.gain:.4f} x level DN^2; decodable by the "
          f"reference {m['decodable']:.1%} of the frame")
    for axis in ("cols", "rows"):
        for rule in ("new", "old", "fixed 100"):
            f = m[(axis, rule)]
            print(f"  {axis} {rule}: accepted {f['accepted']:.1%}; right {f['right_of_accepted']:.2%} of them "
                  f"(right and decodable {f['right_decodable']:.2%}); dim quartile of the decodable kept "
                  f"right {f['dim_kept']:.1%}")
        f = m[(axis, "new")]
        print(f"  {axis} new: predicted wrong {f['predicted_wrong']:.2%} of the accepted; "
              f"{f['outside_reference']:.1%} of the accepted outside the decodable, {f['outside_below_screen']:.0%} "
              f"of those below the screen (row >= {SCREEN_BOTTOM_ROW}); the dim decodable it rejects: median "
              f"misread probability {f['dim_rejected_misread']:.2f}, weakest bit {f['dim_rejected_confidence']:.2f} sigma")


if __name__ == "__main__":
    main()

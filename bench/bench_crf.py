"""Camera response recovery on the two shared HDR sets: OpenCV's raw Debevec curve, the former
running-maximum clamp, and the product's curve (``camera_response_from_brackets``, what
``sac calibrate``'s radiometry runs: a smooth monotone fit of OpenCV's curve,
``engine.calib.monotone``), all from the same OpenCV solve (samples 70, lambda 10, OpenCV's
grid of samples: deterministic).

    PYTHONPATH=. python bench/bench_crf.py

Figures: merged-HDR log r: ``cv2.MergeDebevec`` of the memorial bracket with the curve,
correlated in log with Debevec's published radiance map (non-border pixels). Single-frame
linearisation spread: per frame, the robust std (1.4826 MAD) of log(linearised / t) -
log(published radiance) over
non-border pixels whose code is in 16..240 (frames with >= 1000 such samples), less its median
(a global scale per frame is no error of the curve's shape). Pair spread (reference-free, both sets): per pair of neighbouring exposures,
the robust std of log(lin_b / t_b) - log(lin_a / t_a) over samples in 16..240 in both. Both
spreads: pooled over every sample of every frame (pair), then the range over frames (pairs). Frobisher: max |log curve error| against colour-hdri's reference over codes
24..192 (B, G, R), both normalised at 128.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
# the real data beside the checkout, or where SAC_SHARED_DATA says (a checkout elsewhere)
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", ROOT.parent / "shared" / "data"))
LO, HI = 16, 240


def robust_sigma(values: np.ndarray) -> float:
    """1.4826 x the median absolute deviation: the std of the bulk (misregistered edges and
    the film's specular highlights are heavy tails that a plain std lets dominate)."""
    return float(1.4826 * np.median(np.abs(values - np.median(values))))


def load_memorial(root: Path = SHARED_DATA) -> dict:
    folder = root / "hdr-memorial-debevec"
    rows = [line.split() for line in (folder / "image_list.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")]
    images = [cv2.imread(str(folder / r[0])) for r in rows]
    radiance = cv2.imread(str(folder / "memorial_std_header.hdr"), cv2.IMREAD_UNCHANGED)
    border = np.all(images[8] == [255, 0, 0], axis=-1)  # pure blue = shifted border areas
    return {"images": images, "times": np.array([1.0 / float(r[2]) for r in rows]),
            "radiance": radiance, "mask": ~border & (radiance.min(axis=-1) > 0)}


def load_frobisher(root: Path = SHARED_DATA) -> dict:
    folder = root / "hdr-frobisher-colour"
    ref = np.load(folder / "reference_npy" / "test_camera_response_function_Debevec1997_crfs.npy")
    return {"images": [cv2.imread(str(folder / f"IMG_{k}.jpg")) for k in (2600, 2601, 2602)],
            "times": np.array([0.125, 1.0, 8.0]), "reference": ref[:, ::-1]}  # RGB -> BGR


def opencv_raw(images, times) -> np.ndarray:
    """(256, 3) OpenCV's Debevec curve as it comes, normalised to 1 at 255."""
    curve = cv2.createCalibrateDebevec(samples=70, lambda_=10.0).process(
        images, np.asarray(times, np.float32)).reshape(256, 3).astype(np.float64)
    return curve / curve[-1]


def running_max(curve: np.ndarray) -> np.ndarray:
    """The former product curve: OpenCV's clamped by a running maximum."""
    out = np.maximum.accumulate(np.maximum(curve, 0.0), axis=0)
    return out / out[-1]


def product(images, times) -> np.ndarray:
    from engine.calib.radiometric import camera_response_from_brackets

    return camera_response_from_brackets(images, times).linear


def _lin(curve, image):
    return np.maximum(curve[image, np.arange(3)], 1e-12)


def merged_log_r(s: dict, curve: np.ndarray) -> float:
    merged = cv2.createMergeDebevec().process(s["images"], s["times"].astype(np.float32),
                                              curve.reshape(256, 1, 3).astype(np.float32))
    ok = s["mask"]
    return float(np.corrcoef(np.log(merged[ok].ravel() + 1e-9), np.log(s["radiance"][ok].ravel()))[0, 1])


def _spread(diffs: list[np.ndarray]) -> tuple[float, np.ndarray]:
    """(robust std of every sample pooled, robust std of each group)."""
    return robust_sigma(np.concatenate(diffs)), np.array([robust_sigma(d) for d in diffs])


def frame_spreads(s: dict, curve: np.ndarray) -> tuple[float, np.ndarray]:
    diffs = []
    for image, t in zip(s["images"], s["times"]):
        sel = s["mask"][..., None] & (image >= LO) & (image <= HI)
        if sel.sum() >= 1000:
            diffs.append(np.log(_lin(curve, image)[sel] / t) - np.log(s["radiance"][sel]))
    # a global scale per frame is no error of the curve's shape: compare shapes only
    return _spread([d - np.median(d) for d in diffs])


def pair_spreads(s: dict, curve: np.ndarray) -> tuple[float, np.ndarray]:
    diffs = []
    images, times = s["images"], s["times"]
    for a, b, ta, tb in zip(images, images[1:], times, times[1:]):
        sel = (a >= LO) & (a <= HI) & (b >= LO) & (b <= HI)
        if "mask" in s:
            sel &= s["mask"][..., None]
        if sel.sum() >= 1000:
            diffs.append(np.log(_lin(curve, b)[sel] / tb) - np.log(_lin(curve, a)[sel] / ta))
    return _spread(diffs)


def reference_errors(s: dict, curve: np.ndarray) -> list[float]:
    ref = np.maximum(s["reference"], 1e-6)
    return [float(np.abs((np.log(curve[:, c]) - np.log(curve[128, c]))
                         - (np.log(ref[:, c]) - np.log(ref[128, c])))[24:193].max()) for c in range(3)]


def _three(spread) -> str:
    pooled, each = spread
    return f"{pooled:.4f} pooled, {each.min():.3f}-{each.max():.3f} each"


def main() -> None:
    sets = {"memorial": load_memorial(), "frobisher": load_frobisher()}
    for name, s in sets.items():
        raw = opencv_raw(s["images"], s["times"])
        curves = {"OpenCV raw": raw, "running max (former)": running_max(raw),
                  "ours (product)": product(s["images"], s["times"])}
        print(f"{name} ({len(s['images'])} exposures)")
        for label, curve in curves.items():
            parts = []
            if "radiance" in s:
                parts += [f"merged-HDR log r {merged_log_r(s, curve):.4f}",
                          f"frame spread {_three(frame_spreads(s, curve))}"]
            else:
                parts += ["curve error vs colour-hdri " + " ".join(f"{e:.3f}" for e in reference_errors(s, curve))]
            parts.append(f"pair spread {_three(pair_spreads(s, curve))}")
            print(f"  {label:22s} " + "; ".join(parts))


if __name__ == "__main__":
    main()

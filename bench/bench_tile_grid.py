"""The tile grid in the confocal image of `sac demo --scene blocks`: fixed vs shifted grids.

Runs `sac demo --scene blocks` (truth, and optionally a measured calibration from `sac
calibrate`) with the tile grid fixed (before) and shifted per trial (after), reads
``confocal-normalized.tif`` (NaN = never extracted; set to the image mean) and prints the
spectral power at the tile frequency and its first harmonic over the power of the neighbouring
frequencies (row and column spectra averaged; 1 = no grid). Also the fraction of pixels never
extracted.

    PYTHONPATH=. python bench/bench_tile_grid.py [--measured] [--family permuted]

``--family`` replaces the blocks recipe's pseudo-random tiles (same trials, tiles, margins;
run in this process through ``run_demo(family=)``, which `sac demo` does not expose).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TILE_PX = 8  # the blocks recipe


def grid_peak_ratio(image: np.ndarray, *, tile_px: int = TILE_PX) -> dict:
    """Power at k = n / tile_px and 2 n / tile_px cycles per frame over the median power of the
    neighbouring frequencies k +- 2..5, for the mean row and column power spectra."""
    img = np.asarray(image, np.float64)
    img = np.where(np.isfinite(img), img, np.nanmean(img))
    img = img - img.mean()
    out = {}
    for name, axis in (("cols", 1), ("rows", 0)):
        n = img.shape[axis]
        power = (np.abs(np.fft.rfft(img, axis=axis)) ** 2).mean(axis=1 - axis)
        for harmonic in (1, 2):
            k = round(harmonic * n / tile_px)
            if k + 5 >= power.size:
                continue
            around = np.r_[power[k - 5:k - 1], power[k + 2:k + 6]]
            out[f"{name}_h{harmonic}"] = float(power[k] / np.median(around))
    return out


def grid_peak_over_spectrum(image: np.ndarray, *, tile_px: int, valid: np.ndarray | None = None) -> dict:
    """Issue 20's statistic: for the mean row and the mean column power spectra (invalid
    pixels at the image mean), the power at the tile frequency k = n / tile_px over the 95th
    percentile of the power at every other frequency, the tile frequency's harmonics (and the
    bins next to each) excluded; 1 = the tile frequency stands no higher than the image's own
    spectrum."""
    img = np.asarray(image, np.float64)
    ok = np.isfinite(img) if valid is None else (valid & np.isfinite(img))
    img = np.where(ok, img, img[ok].mean())
    img = img - img.mean()
    out = {}
    for name, axis in (("cols", 1), ("rows", 0)):
        n = img.shape[axis]
        power = (np.abs(np.fft.rfft(img, axis=axis)) ** 2).mean(axis=1 - axis)
        k = n / tile_px
        freq = np.arange(power.size)
        near_harmonic = np.abs(freq / k - np.round(freq / k)) * k <= 1.0
        others = power[(freq >= 1) & ~(near_harmonic & (np.round(freq / k) >= 1))]
        out[name] = float(power[int(round(k))] / np.percentile(others, 95))
    return out


def run_demo(out: Path, *, grid: str, calib: Path | None, family: str | None = None) -> np.ndarray:
    import cv2

    from engine.tiffio import read_tiff

    if family is not None:
        from engine.calib.io import load_calibration
        from engine.demo.run import run_demo as run

        run("blocks", out=out, grid_offsets=grid, family=family,
            calibration=None if calib is None else load_calibration(calib, rig_name="demo"))
        shown = cv2.imread(str(out / "confocal-normalized.png"), cv2.IMREAD_UNCHANGED).astype(np.float64)
        return read_tiff(out / "confocal-normalized.tif"), shown
    cmd = [sys.executable, "-m", "engine.cli.main", "demo", "--scene", "blocks", "--out", str(out),
           "--grid-offsets", grid, "--quiet"]
    if calib is not None:
        cmd += ["--calib", str(calib)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)

    shown = cv2.imread(str(out / "confocal-normalized.png"), cv2.IMREAD_UNCHANGED).astype(np.float64)
    return read_tiff(out / "confocal-normalized.tif"), shown


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--measured", action="store_true", help="also on a measured calibration (slow)")
    ap.add_argument("--family", default=None, help="pattern family instead of the recipe's pseudo-random")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        calibs = {"truth": None}
        if args.measured:
            calib = tmp / "calib.json"
            subprocess.run([sys.executable, "-m", "engine.cli.main", "calibrate", "--rig", "demo",
                            "--out", str(calib)], check=True, cwd=ROOT,
                           env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
            calibs["measured"] = calib
        print(f"{args.family or 'pseudo-random'} tiles; grid power over neighbouring frequencies "
              "(1 = no grid); h1 = tile frequency, h2 = harmonic")
        for label, calib in calibs.items():
            for grid in ("fixed", "random"):
                image, shown = run_demo(tmp / f"{label}-{grid}", grid=grid, calib=calib,
                                        family=args.family)
                never = float(np.mean(~np.isfinite(image)))
                for what, img in (("tif", image), ("png shown", shown)):
                    text = "  ".join(f"{k} {v:6.2f}" for k, v in grid_peak_ratio(img).items())
                    print(f"{label:>8} calibration, {grid:>6} grid, {what:>9}: {text}   "
                          f"never extracted {100 * never:.1f}%")


if __name__ == "__main__":
    main()

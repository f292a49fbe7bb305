"""Quality metrics of a pattern sequence: the paper's three properties (section 4.1).

(1) every tile lit equally often -> extraction counts per tile / pixel;
(2) tiles lit independently -> correlation between tiles over the trials;
(3) every trial equally full -> fill (lit fraction) and duty factor (extracted fraction) per
trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.patterns.grid import TileGrid
from engine.patterns.sequence import PatternSequence


@dataclass(frozen=True)
class PatternMetrics:
    """Metrics of one sequence.

    Attributes
    ----------
    trials : N.
    tile_counts : int (T,) trials in which each tile is lit (tiled families), else None.
    pixel_counts : int32 (rows, cols), n1(x): trials in which pixel x is extracted.
    extractable : bool (rows, cols), pixels the design can extract at all (tile interiors for
        tiled families, every pixel otherwise); pixel statistics are taken over these.
    fill_per_trial, duty_per_trial : float (N,), lit and extracted fraction of the grid.
    tile_corr_mean, tile_corr_max : mean and max |Pearson r| over the trials between pairs of
        tiles (for untiled families: cells of the tile grid, on their lit fraction); NaN when
        fewer than two tiles vary.
    """

    trials: int
    tile_counts: np.ndarray | None
    pixel_counts: np.ndarray
    extractable: np.ndarray
    fill_per_trial: np.ndarray
    duty_per_trial: np.ndarray
    tile_corr_mean: float
    tile_corr_max: float

    @property
    def duty_factor(self) -> float:
        """p: the mean extracted fraction per trial."""
        return float(self.duty_per_trial.mean())

    def summary(self, *, below_k: int = 4) -> dict:
        """JSON-ready figures, with how many tiles / pixels are extracted in < ``below_k`` trials."""
        px = self.pixel_counts[self.extractable]
        out = {"trials": self.trials,
               "pixel_count_min": int(px.min()), "pixel_count_mean": float(px.mean()),
               "pixel_count_max": int(px.max()), f"pixels_below_{below_k}": int((px < below_k).sum()),
               "fill_mean": float(self.fill_per_trial.mean()),
               "fill_min": float(self.fill_per_trial.min()),
               "fill_max": float(self.fill_per_trial.max()),
               "duty_factor": self.duty_factor,
               "tile_corr_mean": self.tile_corr_mean, "tile_corr_max": self.tile_corr_max}
        if self.tile_counts is not None:
            tc = self.tile_counts
            out.update({"tiles": int(tc.size), "tile_count_min": int(tc.min()),
                        "tile_count_mean": float(tc.mean()), "tile_count_max": int(tc.max()),
                        f"tiles_below_{below_k}": int((tc < below_k).sum())})
        return out


def tiles_below(tile_counts: np.ndarray, k: int) -> int:
    """How many tiles are lit in fewer than ``k`` trials."""
    return int((np.asarray(tile_counts) < k).sum())


def tile_correlation(matrix: np.ndarray, *, block: int = 512) -> tuple[float, float]:
    """Mean and max off-diagonal |Pearson r| between the columns of ``matrix`` (N, T).

    Constant columns (a tile always on or always off) have no correlation and are left out.
    Computed by blocks of columns so T x T is never held.
    """
    X = np.asarray(matrix, np.float64)
    X = X - X.mean(axis=0)
    norms = np.linalg.norm(X, axis=0)
    X = X[:, norms > 1e-12] / norms[norms > 1e-12]
    T = X.shape[1]
    if T < 2:
        return float("nan"), float("nan")
    total, peak = 0.0, 0.0
    for start in range(0, T, block):
        R = np.abs(X[:, start:start + block].T @ X)
        rows = np.arange(R.shape[0])
        R[rows, start + rows] = 0.0  # the diagonal
        total += R.sum()
        peak = max(peak, float(R.max()))
    return float(total / (T * (T - 1))), min(peak, 1.0)


def metrics(seq: PatternSequence) -> PatternMetrics:
    """Measure ``seq``: exact from the tile matrix for tiled families, else by rendering
    every trial once."""
    N = len(seq)
    size = seq.shape_rc[0] * seq.shape_rc[1]
    if seq.grid is not None and seq.offsets_rc is not None:
        # a shifted grid: tiles from the matrix, pixels by rendering (every pixel extractable)
        matrix = seq.tile_matrix()
        pixel_counts = np.zeros(seq.shape_rc, np.int32)
        fill, duty = np.empty(N), np.empty(N)
        for t in range(N):
            lit, extract = seq.trial(t)
            pixel_counts += extract
            fill[t], duty[t] = lit.mean(), extract.mean()
        mean, peak = tile_correlation(matrix)
        return PatternMetrics(N, matrix.sum(axis=0), pixel_counts, np.ones(seq.shape_rc, bool),
                              fill, duty, mean, peak)
    if seq.grid is not None:
        grid: TileGrid = seq.grid
        matrix = seq.tile_matrix()
        area = np.bincount(grid.tile_index.ravel(), minlength=grid.n_tiles)
        inner = grid.inner_px if grid.margin_px else np.ones(seq.shape_rc, bool)
        inner_area = np.bincount(grid.tile_index.ravel(), weights=inner.ravel(),
                                 minlength=grid.n_tiles)
        tile_counts = matrix.sum(axis=0)
        pixel_counts = (grid.upsample(tile_counts) * inner).astype(np.int32)
        mean, peak = tile_correlation(matrix)
        return PatternMetrics(N, tile_counts, pixel_counts, inner.copy(),
                              matrix @ area / size, matrix @ inner_area / size, mean, peak)
    grid = TileGrid(seq.shape_rc, seq.params["tile_px"])
    pixel_counts = np.zeros(seq.shape_rc, np.int32)
    fill, duty, cells = np.empty(N), np.empty(N), np.empty((N, grid.n_tiles))
    for t in range(N):
        lit, extract = seq.trial(t)
        pixel_counts += extract
        fill[t], duty[t] = lit.mean(), extract.mean()
        cells[t] = grid.tile_means(lit)
    mean, peak = tile_correlation(cells)
    return PatternMetrics(N, None, pixel_counts, np.ones(seq.shape_rc, bool), fill, duty,
                          mean, peak)

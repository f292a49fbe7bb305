"""The design note's idealised bench as a synthetic model (no noise, no blur).

Every reference pixel is one scene point. ``T`` tiles cover the plane (each point belongs to a
tile); ``M`` projectors; trial ``t`` lights tile ``j`` with ``L[t, j]`` in {0, 1}. An on-plane
point A in tile ``tau`` receives ``W = sum_j w_j`` when its tile is lit. An off-plane point B
(the camera ray meets a surface before the plane) receives projector ``j``'s light through the
tile ``b_j`` its ray crosses: ``I_t = sum_j w_j L[t, b_j]``, with the ``b_j`` independent tiles
other than ``tau`` -- except for a coaxial camera, whose projector 0 ray lands on ``tau``
itself. Points may also carry an albedo factor and extra "global" light from ``G`` further
tiles (for direct/global separation).

Two views: view 0 non-coaxial, view 1 coaxial with projector 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Bench:
    """The model's trials and ground truth.

    trials : (N, V, rows, cols) float32 rectified views of each coded trial.
    lit, extract : (N, rows, cols) bool masks.
    floodlit : (V, rows, cols) float32; probe : (V, rows, cols) only projector 0 lit.
    on_plane : (rows, cols) bool, which points are on the focal plane.
    W : (V, rows, cols) irradiance times albedo when all projectors are on.
    share : coaxial share w_0 / W.
    direct, global_ : (V, rows, cols) ground-truth direct (own tile) and global flood light.
    """

    trials: np.ndarray
    lit: np.ndarray
    extract: np.ndarray
    floodlit: np.ndarray
    probe: np.ndarray
    on_plane: np.ndarray
    W: np.ndarray
    share: float
    fill: float
    direct: np.ndarray
    global_: np.ndarray
    in_margin: np.ndarray


def coded_patterns(rng, *, N: int, T: int, fill: float) -> np.ndarray:
    """(N, T) random binary patterns, each tile lit independently with probability ``fill``."""
    return rng.random((N, T)) < fill


def scan_patterns(T: int) -> np.ndarray:
    """(T, T) scanning sequence: trial t lights tile t only (algorithm 1)."""
    return np.eye(T, dtype=bool)


def make_bench(patterns: np.ndarray, *, M: int, shape_rc=(100, 200), weights=None,
               on_fraction: float = 0.5, albedo_range=(1.0, 1.0), global_tiles: int = 0,
               global_weight: float = 0.0, margin_fraction: float = 0.0, seed: int = 1,
               equal_tiles: bool = False, grid_rc=None, reach_tiles: int | None = None) -> Bench:
    """Render the idealised bench for ``patterns`` (N, T).

    weights : (M,) projector shares w_j (default all 1, so W = M).
    margin_fraction : fraction of each tile's points in its margin (lit, never extracted).
    global_tiles, global_weight : every point also receives ``global_weight`` from each of
        ``global_tiles`` random tiles (light scattered from elsewhere in the scene).
    equal_tiles : every tile holds the same number of points (rows * cols a multiple of T), as
        a real tile grid does; else each point's tile is drawn independently.
    grid_rc, reach_tiles : the T tiles as a (rows, cols) grid (row-major, wrapping round at
        its edges), an off-plane point's rays landing within ``reach_tiles - 1`` tiles of its
        own along rows and columns (a point whose depth keeps its rays near, as a multispot
        spacing assumes); default: anywhere.
    """
    rng = np.random.default_rng(seed)
    N, T = patterns.shape
    rows, cols = shape_rc
    w = np.ones(M) if weights is None else np.asarray(weights, float)
    W0 = w.sum()
    if equal_tiles:
        if (rows * cols) % T:
            raise ValueError(f"equal_tiles: {rows} x {cols} points do not split into {T} tiles")
        tau = rng.permutation(np.arange(rows * cols) % T).reshape(shape_rc)
    else:
        tau = rng.integers(0, T, shape_rc)
    on_plane = rng.random(shape_rc) < on_fraction
    in_margin = rng.random(shape_rc) < margin_fraction
    albedo = rng.uniform(*albedo_range, size=(2, rows, cols))
    lit = patterns[:, tau]                                    # (N, rows, cols)
    extract = lit & ~in_margin
    trials = np.zeros((N, 2, rows, cols))
    flood = np.zeros((2, rows, cols))
    probe = np.zeros((2, rows, cols))
    for v, coaxial in enumerate((False, True)):
        # tiles b_j != tau for every projector, independent of tau
        if reach_tiles is None:
            b = (tau[None] + rng.integers(1, T, (M, rows, cols))) % T
        else:
            gr, gc = grid_rc
            span = 2 * reach_tiles - 1                      # offsets -(reach-1)..reach-1
            step = rng.integers(1, span * span, (M, rows, cols))   # never (0, 0)
            centre = span * span // 2
            step = np.where(step <= centre, step - 1, step)  # skip the centre: own tile
            di, dj = step // span - (reach_tiles - 1), step % span - (reach_tiles - 1)
            b = ((tau // gc + di) % gr)[...] * gc + (tau % gc + dj) % gc
        if coaxial:
            b[0] = tau
        off = np.zeros((N, rows, cols))
        for j in range(M):
            off += w[j] * patterns[:, b[j]]
        on = W0 * lit
        trials[:, v] = np.where(on_plane, on, off)
        flood[v] = W0
        probe[v] = w[0]
    direct = albedo * np.where(on_plane, W0, 0.0)
    glob = np.zeros((2, rows, cols))
    if global_tiles:
        for v in range(2):
            c = rng.integers(0, T, (global_tiles, rows, cols))
            trials[:, v] += global_weight * patterns[:, c].sum(axis=1)
            flood[v] += global_weight * global_tiles
            glob[v] = global_weight * global_tiles
    trials *= albedo[None]
    flood *= albedo
    probe *= albedo
    glob = albedo * glob
    return Bench(trials.astype(np.float32), lit, extract, flood.astype(np.float32),
                 probe.astype(np.float32), on_plane, (albedo * W0).astype(np.float32),
                 float(w[0] / W0), float(patterns.mean()), direct.astype(np.float32),
                 glob.astype(np.float32), in_margin)


def accumulate(bench: Bench, acc, *, floodlit: bool = True, probe: bool = False):
    """Feed the bench's trials into ``acc`` one at a time; returns ``acc``."""
    for t in range(bench.trials.shape[0]):
        acc.add_trial(bench.trials[t], lit=bench.lit[t], extract=bench.extract[t])
    if floodlit:
        acc.add_floodlit(bench.floodlit)
    if probe:
        acc.add_coaxial_probe(bench.probe)
    return acc


def make_pattern_bench(masks, *, M: int, far_px: int, on_fraction: float = 0.5, seed: int = 1) -> Bench:
    """The idealised bench for per-pixel patterns (any family's ``(lit, extract)`` masks, N of
    them): an on-plane point at x receives ``M L_t(x)``; an off-plane point receives
    ``sum_j L_t(x + d_j)``, its M rays displaced by ``d_j`` uniformly over the displacements
    more than ``far_px`` away along rows or columns (Chebyshev) that stay on the grid. View 0
    only (non-coaxial)."""
    rng = np.random.default_rng(seed)
    lit = np.stack([np.asarray(m[0], bool) for m in masks])
    extract = np.stack([np.asarray(m[1], bool) for m in masks])
    N, rows, cols = lit.shape
    on_plane = rng.random((rows, cols)) < on_fraction
    rr, cc = np.mgrid[0:rows, 0:cols]
    off = np.zeros((N, rows, cols))
    for _ in range(M):
        while True:   # redraw the rays that stay within far_px or leave the grid
            tr, tc = rng.integers(0, rows, (rows, cols)), rng.integers(0, cols, (rows, cols))
            far = np.maximum(np.abs(tr - rr), np.abs(tc - cc)) > far_px
            if far.mean() > 0.5:
                break
        # pixels whose draw was near: take the mirror point, which is then far enough
        tr = np.where(far, tr, (rr + rows // 2) % rows)
        tc = np.where(far, tc, (cc + cols // 2) % cols)
        off += lit[:, tr, tc]
    trials = np.where(on_plane, M * lit, off)[:, None].astype(np.float32)
    W = np.full((1, rows, cols), M, np.float32)
    zeros = np.zeros((1, rows, cols), np.float32)
    return Bench(trials, lit, extract, W.copy(), zeros, on_plane, W, 0.0, float(lit.mean()),
                 zeros, zeros, ~extract.any(axis=0))

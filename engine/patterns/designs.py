"""Tile designs: which tiles are lit in which trial (rows of the N x T matrix of the paper).

Each function returns bool rows of the paper's N x T illumination matrix (trials x tiles).
Row-generating functions are cheap per trial so a sequence can render trial ``t`` without
holding the matrix; only the randomly permuted tiling needs the whole matrix (its swaps are
global) and builds it once.
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache

import numpy as np

from engine.errors import SacError


def trial_rng(seed: int, t: int, stream: int = 0) -> np.random.Generator:
    """Independent generator for trial ``t`` of ``seed``: trials render in any order."""
    return np.random.default_rng([int(seed), int(stream), int(t)])


def scan_row(t: int, *, n_tiles: int) -> np.ndarray:
    """Algorithm 1: trial ``t`` lights tile ``t`` alone (lexicographic order)."""
    row = np.zeros(n_tiles, bool)
    row[t] = True
    return row


def multispot_row(t: int, *, grid_rc: tuple[int, int], spacing_tiles: int) -> np.ndarray:
    """Nipkow-disk scan: tiles on a lattice of pitch ``spacing_tiles`` lit together.

    Tile (i, j) is lit in trial ``(i % s) * s + (j % s)``, so ``N = s**2`` trials light every
    tile exactly once and two tiles lit in one trial are at least ``s`` tiles apart along
    rows or columns.
    """
    s = spacing_tiles
    i = np.arange(grid_rc[0]) % s
    j = np.arange(grid_rc[1]) % s
    return ((i[:, None] * s + j[None, :]) == t).ravel()


def pseudo_random_row(seed: int, t: int, *, n_tiles: int, fill: float) -> np.ndarray:
    """A coin of probability ``fill`` per tile, independent per trial."""
    return trial_rng(seed, t).random(n_tiles) < fill


# Primitive polynomials over GF(2), x^k + sum x^e + 1, as (k, e...): their linear recurrences
# give maximal-length sequences of period 2^k - 1 (checked in the tests).
_PRIMITIVE = {2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
              9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 11, 10, 4), 13: (13, 12, 11, 8),
              14: (14, 13, 12, 2), 15: (15, 14), 16: (16, 15, 13, 4)}


@lru_cache(maxsize=8)
def m_sequence(order: int) -> np.ndarray:
    """bool (order,): a maximal-length sequence of period ``order = 2**k - 1``.

    It has ``(order + 1) / 2`` ones and any two distinct cyclic shifts of it share
    ``(order + 1) / 4`` of them (two-level autocorrelation), which is what makes its
    circulant an S-matrix.
    """
    k = order.bit_length()
    taps = _PRIMITIVE[k]
    exps = list(taps[1:]) + [0]
    seq = [0] * (k - 1) + [1]
    for n in range(order - k):
        bit = 0
        for e in exps:
            bit ^= seq[n + e]
        seq.append(bit)
    out = np.array(seq, bool)
    out.setflags(write=False)
    return out


def s_matrix_row(t: int, *, order: int, n_tiles: int) -> np.ndarray:
    """Row ``t`` of the cyclic S-matrix of ``order = 2**k - 1``: its first ``n_tiles`` columns.

    S[t, j] = s[(t + j) mod order] for the m-sequence s. Every column has ``(order + 1) / 2``
    ones and any two columns overlap in ``(order + 1) / 4``; because each row is a window of
    the m-sequence, a subset of consecutive columns keeps rows close to half full (the
    Sylvester construction does not: some of its rows light a single tile of the subset).
    """
    return m_sequence(order)[(t + np.arange(n_tiles)) % order]


def check_s_matrix_order(trials: int, n_tiles: int) -> None:
    if (trials + 1) & trials or not 3 <= trials <= 2 ** max(_PRIMITIVE) - 1:
        raise SacError(f"trials={trials} for the hadamard family must be 2**k - 1 (3, 7, 15, "
                       f"31, ..., {2 ** max(_PRIMITIVE) - 1})")
    if n_tiles > trials:
        raise SacError(f"hadamard with trials={trials} addresses at most {trials} tiles but the "
                       f"grid has {n_tiles}: raise tile_px or trials")


def fill_denominator(fill: float, *, trials: int, n_tiles: int) -> int:
    """n of the fill m/n a permuted design of this size uses: trials per set that lights
    every tile m times (``permuted_design(in_sets=True)``)."""
    return Fraction(float(fill)).limit_denominator(max(trials, n_tiles)).denominator


def fill_fraction(fill: float, *, trials: int, n_tiles: int) -> Fraction:
    """The fill as ``m/n`` with ``n`` dividing both ``trials`` and ``n_tiles``, else ``SacError``."""
    frac = Fraction(float(fill)).limit_denominator(max(trials, n_tiles))
    if abs(float(frac) - fill) > 1e-9:
        raise SacError(f"fill={fill} of a randomly permuted tiling must be a fraction m/n with "
                       f"n dividing trials={trials} and the tile count {n_tiles}")
    n = frac.denominator
    if trials % n:
        raise SacError(f"trials={trials} must be a multiple of {n} for a balanced design of "
                       f"fill {frac}")
    if n_tiles % n:
        raise SacError(f"the tile count {n_tiles} must be a multiple of {n} for a balanced "
                       f"design of fill {frac}: change tile_px or shape_rc")
    return frac


def block_design(trials: int, n_tiles: int, frac: Fraction) -> np.ndarray:
    """The paper's balanced block design: n x n blocks, m lit blocks per block row and column.

    Returns bool (trials, n_tiles): every row has ``n_tiles * m/n`` ones, every column
    ``trials * m/n``.
    """
    m, n = frac.numerator, frac.denominator
    a = np.arange(trials) // (trials // n)
    b = np.arange(n_tiles) // (n_tiles // n)
    return (b[None, :] - a[:, None]) % n < m


def _pick_swap(M: np.ndarray, rng: np.random.Generator, sets: int = 1):
    """Random (i1, i2, j1, j2) with M[i1,j1] = M[i2,j2] = 1 and M[i1,j2] = M[i2,j1] = 0; with
    ``sets`` > 1 both rows of one set (rows equal modulo ``sets``)."""
    if sets > 1:
        i = rng.integers(sets)
        i1, i2 = i + sets * rng.choice(M.shape[0] // sets, 2, replace=False)
    else:
        i1, i2 = rng.choice(M.shape[0], 2, replace=False)
    only1 = np.flatnonzero(M[i1] > M[i2])
    if only1.size == 0:  # equal rows (equal row sums make "only in i2" empty too)
        return None
    only2 = np.flatnonzero(M[i2] > M[i1])
    return i1, i2, only1[rng.integers(only1.size)], only2[rng.integers(only2.size)]


def _mix(M: np.ndarray, rounds: int, rng: np.random.Generator, sets: int = 1) -> None:
    """Shuffle ``M`` in place by balance-keeping swaps, a row pair at a time.

    For rows a, b the columns where they differ hold one 1 each; dealing those 1s between a
    and b at random (a keeps as many as it had) is a product of the paper's 4-entry swaps, so
    every row and column sum is kept. Each round pairs all rows at random (within each set of
    rows equal modulo ``sets``, which keeps every set's column sums too).
    """
    N = M.shape[0]
    for _ in range(rounds):
        order = np.concatenate([i + sets * rng.permutation(N // sets) for i in range(sets)])
        pairs = [(a, b) for i in range(sets) for a, b in
                 zip(order[i * (N // sets):(i + 1) * (N // sets)][0::2],
                     order[i * (N // sets):(i + 1) * (N // sets)][1::2])]
        for a, b in pairs:
            cols = np.flatnonzero(M[a] != M[b])
            if cols.size:
                dealt = rng.permutation(M[a, cols])
                M[a, cols] = dealt
                M[b, cols] = ~dealt


def permuted_design(trials: int, n_tiles: int, fill: float, *, seed: int,
                    mix_rounds: int | None = None, greedy_swaps: int | None = None,
                    set_trials: int | None = None) -> np.ndarray:
    """Randomly permuted tiling: balanced block design, then balance-keeping 4-entry swaps.

    ``set_trials``: for a grid shifted per set of trials, a multiple k n of the fill's
    denominator dividing N. Trials equal modulo ``S = N / set_trials`` form a set (k of each
    block row of the block design, fill m/n), in which every tile is lit exactly k m times;
    swaps stay inside a set, so that stays true, and a pixel whose set shares one grid offset
    is extracted k m times per set wherever the offset puts its margins.
    The tile count need not be a multiple of n: the design is made for the next multiple and
    cut, so every tile keeps its N m/n trials and a trial lights ``T m/n`` tiles to within the
    columns cut (fewer than n).

    A swap inverts ``M[i1,j1] = M[i2,j2] = 1, M[i1,j2] = M[i2,j1] = 0``, which keeps every row
    and column sum. ``mix_rounds`` rounds (default 8) of random swaps between randomly paired
    rows first break the block structure; then ``greedy_swaps`` single-swap proposals (default
    ``min(4 T, 20000)``) are kept only when they lower ``sum |G_jk - N f^2|`` over tile pairs,
    ``G = M^T M``: with equal column sums that is the sum of |covariance| between tiles, so
    mean |r| falls below what random balanced (or pseudo-random) matrices give.

    Returns
    -------
    bool (trials, n_tiles)
    """
    kept = n_tiles
    if set_trials:   # pad to a multiple of the fill's denominator, cut below
        n = fill_denominator(fill, trials=trials, n_tiles=n_tiles)
        n_tiles = -(-n_tiles // n) * n
    frac = fill_fraction(fill, trials=trials, n_tiles=n_tiles)
    M = block_design(trials, n_tiles, frac)
    sets = 1
    if set_trials:
        if set_trials % frac.denominator or trials % set_trials:
            raise SacError(f"set_trials={set_trials} must be a multiple of {frac.denominator} "
                           f"dividing trials={trials}")
        sets = trials // set_trials
    if trials < 2 or frac in (0, 1) or trials == sets:
        return M[:, :kept]
    rng = np.random.default_rng([int(seed), 7])
    _mix(M, 8 if mix_rounds is None else mix_rounds, rng, sets)
    n_greedy = min(4 * n_tiles, 20000) if greedy_swaps is None else greedy_swaps
    Mf = M.astype(np.float32)
    target = np.float32(trials * float(frac) ** 2)
    for _ in range(n_greedy):
        pick = _pick_swap(M, rng, sets)
        if pick is None:
            continue
        i1, i2, j1, j2 = pick
        # Column j1 gains row i2 and loses row i1, column j2 the reverse: G[j1, k] changes by
        # M[i2, k] - M[i1, k] and G[j2, k] by the opposite; G[j1, j2] does not change. Rows
        # of G are computed when needed (N x T work) so T x T is never held.
        diff = Mf[i2] - Mf[i1]
        diff[[j1, j2]] = 0.0
        g1 = Mf[:, j1] @ Mf - target
        g2 = Mf[:, j2] @ Mf - target
        delta = (np.abs(g1 + diff) - np.abs(g1)).sum() + (np.abs(g2 - diff) - np.abs(g2)).sum()
        if delta < 0:
            for a, b, value in ((i1, j1, False), (i2, j2, False), (i1, j2, True), (i2, j1, True)):
                M[a, b] = value
                Mf[a, b] = value
    return M[:, :kept]

"""Orthogonal codes on a coloured tile grid: the tile rows of the ``designed`` family.

Every tile of colour ``k`` follows one column of a normalised Hadamard matrix of order ``N``
(lit where the entry is +1, or its complement), so each tile is lit in exactly ``N / 2`` of
the ``N`` trials of a set and two tiles of different colours are lit together in exactly
``N / 4``: ``G_ab = N f^2`` at ``f = 1/2``, the overlap that leaves no off-plane residual
(``docs/patterns.md``, "Designed for the rig"). The colour of tile ``(r, c)`` is the lattice
colouring ``(a r + b c) mod K`` (``K <= N - 1``): translation-invariant, so the shifted grid
keeps it, and which tile differences share a colour is the sublattice ``a dr + b dc = 0 mod K``.

A design of ``sets`` sets of ``N`` trials gives each set its own column per colour, its own
complements (chosen so that every trial lights about half the tiles) and, on a shifted grid,
its own grid offset; within a set every pixel stays in one tile, so the overlaps hold per set.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from engine.errors import SacError

MAX_ORDER = 4096


def _paley_primes(limit: int) -> list[int]:
    """Primes q = 3 mod 4 with q + 1 <= limit (Paley's construction I)."""
    sieve = np.ones(limit + 1, bool)
    sieve[:2] = False
    for p in range(2, int(limit ** 0.5) + 1):
        if sieve[p]:
            sieve[p * p::p] = False
    return [int(q) for q in np.nonzero(sieve)[0] if q % 4 == 3 and q + 1 <= limit]


@lru_cache(maxsize=1)
def hadamard_orders(limit: int = MAX_ORDER) -> tuple[int, ...]:
    """The Hadamard orders this module builds, up to ``limit``: 2^k (Sylvester) and
    2^k (q + 1) for primes q = 3 mod 4 (Paley I, Kronecker products), from 4 up."""
    orders = {2 ** k for k in range(2, 13) if 2 ** k <= limit}
    for q in _paley_primes(limit):
        n = q + 1
        while n <= limit:
            orders.add(n)
            n *= 2
    return tuple(sorted(orders))


def _paley(q: int) -> np.ndarray:
    residues = np.zeros(q, np.int8)
    residues[np.unique((np.arange(1, q) ** 2) % q)] = 1
    chi = np.where(residues == 1, 1, -1).astype(np.int8)
    chi[0] = 0
    i = np.arange(q)
    Q = chi[(i[None, :] - i[:, None]) % q]
    S = np.zeros((q + 1, q + 1), np.int8)
    S[0, 1:] = 1
    S[1:, 0] = -1
    S[1:, 1:] = Q
    return S + np.eye(q + 1, dtype=np.int8)


@lru_cache(maxsize=16)
def hadamard_matrix(order: int) -> np.ndarray:
    """int8 (order, order) of +-1 with H^T H = order I, normalised: row 0 and column 0 all +1
    (so columns 1.. are balanced). ``order`` must be one of ``hadamard_orders()``."""
    if order not in hadamard_orders():
        raise SacError(f"no Hadamard matrix of order {order} here (orders: "
                       f"{', '.join(map(str, hadamard_orders()[:10]))}, ...)")
    primes, n = set(_paley_primes(order)), order
    while n > 1 and (n - 1) not in primes:
        n //= 2
    base = _paley(n - 1) if n > 1 else np.ones((1, 1), np.int8)
    H = base
    sylvester = np.array([[1, 1], [1, -1]], np.int8)
    while H.shape[0] < order:
        H = np.kron(sylvester, H)
    H = H * H[0][None, :]           # row 0 all +1 (column signs)
    H = H * H[:, 0][:, None]        # column 0 all +1 (row signs keep the columns orthogonal)
    return H.astype(np.int8)


def smallest_order(colours: int) -> int | None:
    """The fewest trials of one set that give ``colours`` orthogonal balanced columns."""
    return next((n for n in hadamard_orders() if n - 1 >= colours), None)


def tile_colours(grid_rc, *, colours: int, step_rc) -> np.ndarray:
    """int (n_tiles,): ``(a r + b c) mod K`` for tile (r, c), row-major."""
    a, b = (int(v) for v in step_rc)
    r, c = np.divmod(np.arange(grid_rc[0] * grid_rc[1]), grid_rc[1])
    return (a * r + b * c) % int(colours)


def check_code(trials: int, *, colours: int, order: int | None = None) -> tuple[int, int]:
    """(order, sets) of a design of ``trials`` with ``colours`` colours (``SacError`` saying
    which trial counts work otherwise). ``order`` None: the smallest order dividing
    ``trials`` that has enough columns (the most sets)."""
    if colours < 1:
        raise SacError(f"colours={colours} must be >= 1")
    fits = [n for n in hadamard_orders() if n - 1 >= colours and trials % n == 0]
    if order is not None:
        if order not in hadamard_orders() or order - 1 < colours or trials % order:
            raise SacError(f"code_order={order} must be a Hadamard order > colours={colours} "
                           f"dividing trials={trials}")
        return order, trials // order
    if not fits:
        low = smallest_order(colours)
        raise SacError(f"trials={trials}: {colours} colours need sets of a Hadamard order >= "
                       f"{low} (e.g. trials={low} or {2 * low})" if low else
                       f"{colours} colours need more than {MAX_ORDER} trials per set")
    return fits[0], trials // fits[0]


def set_tables(seed: int, *, order: int, sets: int, colour_counts: np.ndarray,
               draws: int = 16) -> np.ndarray:
    """bool (sets, order, K): lit per (set, row, colour).

    Each set deals the colours distinct columns 1..order-1 at random and complements some
    (a complement keeps a column balanced and orthogonal to the others; column 0, all lit,
    is never used): from ``draws`` random starts, single complements are flipped while they
    bring the fullest and emptiest trials nearer half the tiles, and the best is kept.
    """
    H = (hadamard_matrix(order) > 0)
    K = len(colour_counts)
    weights = np.asarray(colour_counts, float) / max(1.0, float(np.sum(colour_counts)))
    tables = np.empty((sets, order, K), bool)
    for s in range(sets):
        rng = np.random.default_rng([int(seed), 13, s])
        best, best_cost = None, np.inf
        for _ in range(draws):
            cols = H[:, 1 + rng.permutation(order - 1)[:K]]
            if K <= 12:  # every choice of complements (4096 at most)
                flips = ((np.arange(2 ** K)[:, None] >> np.arange(K)) & 1).astype(bool)
                costs = np.abs((cols[None] ^ flips[:, None, :]) @ weights - 0.5).max(axis=1)
                flip = flips[int(np.argmin(costs))]
            else:
                flip = rng.integers(0, 2, K).astype(bool)
            cost = np.abs((cols ^ flip) @ weights - 0.5).max()
            improved = True
            while improved:
                improved = False
                for k in range(K):
                    flip[k] = ~flip[k]
                    trial = np.abs((cols ^ flip) @ weights - 0.5).max()
                    if trial < cost - 1e-12:
                        cost, improved = trial, True
                    else:
                        flip[k] = ~flip[k]
            if cost < best_cost:
                best, best_cost = cols ^ flip, cost
        tables[s] = best
    return tables


def designed_rows(seed: int, *, grid_rc, trials: int, colours: int, step_rc,
                  order: int | None = None):
    """``(tile_row(t), order, sets)``: trial ``t`` belongs to set ``t // order``."""
    order, sets = check_code(trials, colours=colours, order=order)
    colour = tile_colours(grid_rc, colours=colours, step_rc=step_rc)
    tables = set_tables(seed, order=order, sets=sets,
                        colour_counts=np.bincount(colour, minlength=colours))
    tables.setflags(write=False)

    def tile_row(t: int) -> np.ndarray:
        s, r = divmod(int(t), order)
        return tables[s, r][colour]
    return tile_row, order, sets

"""The tile grid on the reference plane: tile index <-> pixels, lit and extraction masks.

Tiles are ``tile_px`` squares laid from the grid origin (row 0, col 0); the last row and
column of tiles are clipped by the edge of the reference grid when ``shape_rc`` is not a
multiple of ``tile_px``. A grid with ``shifted=True`` is rendered moved up and left by a
per-trial offset ``(d_row, d_col)`` in ``[0, tile_px)``: pixel (r, c) then lies in tile
``((r + d_row) // tile_px, (c + d_col) // tile_px)``, so it has one more row and column of
tiles, and the margins (never extracted on a fixed grid) fall elsewhere in every trial. Tile ``j`` is at grid position ``divmod(j, grid_cols)`` (row-major,
the lexicographic order of the paper's algorithm 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from engine.errors import SacError
from engine.storage.limits import check_image_shape


def check_positive_int(value, name: str) -> int:
    """``value`` as an int, or a ``SacError`` naming ``name`` when it is not a positive integer."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise SacError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_shape_rc(shape_rc) -> tuple[int, int]:
    """``shape_rc`` as ``(rows, cols)`` of positive ints, else a ``SacError``."""
    try:
        rows, cols = shape_rc
    except (TypeError, ValueError):
        raise SacError(f"shape_rc must be (rows, cols), got {shape_rc!r}") from None
    shape = check_positive_int(rows, "shape_rc rows"), check_positive_int(cols, "shape_rc cols")
    return check_image_shape(shape, name="reference grid")


@dataclass(frozen=True)
class TileGrid:
    """A grid of square tiles with a margin.

    Attributes
    ----------
    shape_rc : (rows, cols) of the reference grid in pixels.
    tile_px : tile side in reference pixels.
    margin_px : margin removed on each side of a lit tile to give its extraction area.
    shifted : rendered with a per-trial offset (one extra row and column of tiles).
    """

    shape_rc: tuple[int, int]
    tile_px: int
    margin_px: int = 0
    shifted: bool = False

    def __post_init__(self):
        check_shape_rc(self.shape_rc)
        check_positive_int(self.tile_px, "tile_px")
        if isinstance(self.margin_px, bool) or not isinstance(self.margin_px, (int, np.integer)) \
                or self.margin_px < 0:
            raise SacError(f"margin_px must be an integer >= 0, got {self.margin_px!r}")
        if 2 * self.margin_px >= self.tile_px:
            raise SacError(f"margin_px={self.margin_px} must be less than half of "
                           f"tile_px={self.tile_px} (nothing would be extracted)")
        if self.tile_px > min(self.shape_rc):
            raise SacError(f"tile_px={self.tile_px} is larger than the reference grid "
                           f"{self.shape_rc[0]}x{self.shape_rc[1]}")

    @property
    def grid_rc(self) -> tuple[int, int]:
        """(tile rows, tile cols)."""
        extra = self.tile_px - 1 if self.shifted else 0
        return (-(-(self.shape_rc[0] + extra) // self.tile_px),
                -(-(self.shape_rc[1] + extra) // self.tile_px))

    @property
    def n_tiles(self) -> int:
        return self.grid_rc[0] * self.grid_rc[1]

    @cached_property
    def inner_px(self) -> np.ndarray:
        """bool (rows, cols): pixels at least ``margin_px`` inside their own tile."""
        def axis(n: int) -> np.ndarray:
            pos = np.arange(n) % self.tile_px
            return (pos >= self.margin_px) & (pos < self.tile_px - self.margin_px)
        return axis(self.shape_rc[0])[:, None] & axis(self.shape_rc[1])[None, :]

    @cached_property
    def tile_index(self) -> np.ndarray:
        """int32 (rows, cols): the tile each pixel belongs to."""
        rows, cols = self.shape_rc
        r = np.arange(rows) // self.tile_px
        c = np.arange(cols) // self.tile_px
        return (r[:, None] * self.grid_rc[1] + c[None, :]).astype(np.int32)

    def upsample(self, tile_values: np.ndarray) -> np.ndarray:
        """Per-tile values (n_tiles,) -> per-pixel image (rows, cols), same dtype."""
        grid = np.asarray(tile_values).reshape(self.grid_rc)
        img = np.repeat(np.repeat(grid, self.tile_px, axis=0), self.tile_px, axis=1)
        return img[:self.shape_rc[0], :self.shape_rc[1]]

    def _inner_at(self, offset_rc) -> np.ndarray:
        d_row, d_col = offset_rc
        def axis(n: int, d: int) -> np.ndarray:
            pos = (np.arange(n) + d) % self.tile_px
            return (pos >= self.margin_px) & (pos < self.tile_px - self.margin_px)
        return axis(self.shape_rc[0], d_row)[:, None] & axis(self.shape_rc[1], d_col)[None, :]

    def render(self, tiles_on: np.ndarray, *, offset_rc=(0, 0)) -> tuple[np.ndarray, np.ndarray]:
        """Lit and extraction masks of one trial.

        Parameters
        ----------
        tiles_on : bool (n_tiles,), which tiles are lit.
        offset_rc : (d_row, d_col) in [0, tile_px), the trial's shift (``shifted`` grids only).

        Returns
        -------
        lit : bool (rows, cols), the whole lit tiles (margins included).
        extract : bool (rows, cols), the lit tiles shrunk by ``margin_px`` on each side.
        """
        d_row, d_col = (int(v) for v in offset_rc)
        if not (d_row or d_col):
            lit = self.upsample(np.asarray(tiles_on, bool))
            return lit, lit & self.inner_px if self.margin_px else lit.copy()
        if not self.shifted or not (0 <= d_row < self.tile_px and 0 <= d_col < self.tile_px):
            raise SacError(f"offset_rc {tuple(offset_rc)} needs a shifted grid and offsets in "
                           f"[0, {self.tile_px})")
        grid = np.asarray(tiles_on, bool).reshape(self.grid_rc)
        full = np.repeat(np.repeat(grid, self.tile_px, axis=0), self.tile_px, axis=1)
        rows, cols = self.shape_rc
        lit = np.ascontiguousarray(full[d_row:d_row + rows, d_col:d_col + cols])
        return lit, lit & self._inner_at((d_row, d_col)) if self.margin_px else lit.copy()

    def tile_means(self, image: np.ndarray) -> np.ndarray:
        """Mean of ``image`` (rows, cols) over each tile (clipped tiles: over their pixels).

        Returns float64 (n_tiles,).
        """
        idx = self.tile_index.ravel()
        sums = np.bincount(idx, weights=np.asarray(image, float).ravel(), minlength=self.n_tiles)
        counts = np.bincount(idx, minlength=self.n_tiles)
        return sums / counts


def _bit_reversed(n: int) -> list[int]:
    """0..n-1 in an order whose every prefix of length 2**j is spread evenly (van der Corput)."""
    bits = max(1, (n - 1).bit_length())
    order = sorted(range(1 << bits), key=lambda v: int(f"{v:0{bits}b}"[::-1], 2))
    return [v for v in order if v < n]


def grid_shifts(seed: int, trials: int, tile_px: int) -> np.ndarray:
    """(trials, 2) int per-trial grid offsets (d_row, d_col) in [0, tile_px).

    The offsets run along the lines ``d_col = d_row + c (mod tile_px)`` of the offset lattice,
    the lines taken in van der Corput order of ``c`` and each line whole before the next, then
    dealt to the trials in random order. Each line spreads the margins evenly over the rows
    and the columns; ``tile_px / 2`` lines (an even ``tile_px``) form the lattice's index-2
    subgroup, over which the expected extraction count is the same at every pixel of a tile
    for a margin of one pixel (and over all ``tile_px`` lines for any margin).
    """
    rng = np.random.default_rng([int(seed), 7])
    pairs: list[tuple[int, int]] = []
    while len(pairs) < trials:
        for c in _bit_reversed(tile_px):
            rows = rng.permutation(tile_px)
            pairs.extend((int(r), int((r + c) % tile_px)) for r in rows)
    chosen = np.array(pairs[:trials], np.int64)
    return chosen[rng.permutation(trials)]


def lattice_shifts(seed: int, count: int, tile_px: int, margin_px: int) -> np.ndarray:
    """(count, 2) int grid offsets for a few trials (or sets of trials) sharing each offset,
    from the lattice of pitch ``p = 2 margin_px`` when it divides ``tile_px`` (``s = tile_px /
    p`` points along each axis), else ``grid_shifts``: as many whole cosets ``(a + p i,
    b + p j)`` (s * s points, random a, b) as fit, then as many transversals ``(a + p i,
    b + p sigma(i))`` (s points, sigma a random permutation), the rest from ``grid_shifts``.

    A pixel is in the margin for the offsets that put it within ``margin_px`` of a tile edge:
    a window of p x p offsets (cyclically), which holds exactly one point of each coset, so
    every pixel is extracted for the same number of offsets and sits at the same multiset of
    distances from the tile edges (by the tile's symmetry): no pixel is favoured, even where
    ``grid_shifts``' lines need more offsets than there are. The window's rows meet one point
    of a transversal and its columns one, so every pixel is inside the tile for s - 1 or s - 2
    of its points: with fewer offsets than a coset (the lab's first design, 8 trials of 16 px
    tiles with 2 px margins: 4 sets) no pixel is left out, the counts are 2 or 3, and nothing
    repeats at a fraction of the tile (``grid_shifts`` drew 4 offsets there that left up to 1
    pixel in 16 in the margin every time; a 2 x 2 grid of offsets half a tile apart covers too,
    but its counts 1, 2, 4 drew a half-tile grid on the confocal image).
    """
    p = 2 * int(margin_px)
    if p == 0 or tile_px % p:
        return grid_shifts(seed, count, tile_px)
    rng = np.random.default_rng([int(seed), 11])
    side = tile_px // p
    i, j = np.divmod(np.arange(side * side), side)
    chosen = []
    for _ in range(count // (side * side)):
        a, b = rng.integers(p, size=2)
        chosen.append(np.stack([(a + p * i) % tile_px, (b + p * j) % tile_px], axis=1))
    left = count % (side * side)
    if side > 1:
        for _ in range(left // side):
            a, b = rng.integers(p, size=2)
            rows = np.arange(side)
            chosen.append(np.stack([(a + p * rows) % tile_px,
                                    (b + p * rng.permutation(side)) % tile_px], axis=1))
        left %= side
    chosen.append(grid_shifts(seed, left, tile_px).reshape(-1, 2))
    chosen = np.concatenate(chosen).astype(np.int64)
    return chosen[rng.permutation(count)]

"""Lazy pattern sequences on the reference grid, and the one entry point ``generate``.

A ``PatternSequence`` keeps only its parameters (and, for the randomly permuted tiling, its
N x T tile matrix) and renders trial ``t`` on demand, so a 1000-trial acquisition holds one
trial's images at a time. ``params`` is JSON-ready and ``from_params(params)`` rebuilds the
same sequence (patterns are deterministic per seed). The families and their builders are the
table of ``engine.patterns.families``.
"""

from __future__ import annotations

from typing import Callable, Iterator

import numpy as np

from engine.errors import SacError
from engine.storage.limits import check_number
from engine.patterns import freeform
from engine.patterns.fill_model import FillModel, measured_fill_model
from engine.patterns.families import (FAMILIES, TILED, Build, check_fill, family as family_row,  # noqa: F401
                                      load_matte, scan_passes)
from engine.patterns.grid import TileGrid, check_positive_int, check_shape_rc, grid_shifts



#: Trials a correlated family's fill model is measured on (its statistics are the same in
#: every trial; 16 give its own area to about 1 %).
FILL_MODEL_TRIALS = 16


class PatternSequence:
    """N trials of illumination patterns, rendered lazily.

    Attributes
    ----------
    family : str, one of ``FAMILIES``.
    shape_rc : (rows, cols) of the reference grid.
    grid : TileGrid or None; the tile grid of tiled families (None for untiled ones).
    fill : float, the lit fraction f averaged over trials and pixels (exact for balanced
        designs, the coin probability for pseudo-random ones); the estimators' ``f``.
    params : JSON-ready dict; ``from_params(params)`` reproduces the sequence.
    is_binary : False only for a matte with values strictly between 0 and 1.
    """

    def __init__(self, family: str, params: dict, *, shape_rc, trials: int, fill: float,
                 grid: TileGrid | None = None, tile_row: Callable | None = None,
                 masks: Callable | None = None, matte: np.ndarray | None = None,
                 margin_px: int = 0, offsets_rc: np.ndarray | None = None,
                 erode_extract: bool = False, fill_model: FillModel | None = None,
                 correlation_radius_px: int | None = None):
        self.family, self.params, self.shape_rc = family, params, tuple(shape_rc)
        self.fill, self.grid = float(fill), grid
        self.offsets_rc = offsets_rc  # (trials, 2) per-trial grid shifts, or None (fixed grid)
        self._trials, self._tile_row, self._masks, self._matte = trials, tile_row, masks, matte
        self._margin_px = margin_px
        # tiled: extract the lit mask eroded by the margin (a margin pixel is extracted when
        # the tile across the edge is lit too) instead of the tile interiors
        self._erode_extract = bool(erode_extract)
        self._fill_model = fill_model
        self._correlation_radius_px = correlation_radius_px
        self.is_binary = matte is None or bool(np.all((matte == 0) | (matte == 1)))

    def __len__(self) -> int:
        return self._trials

    @property
    def own_area_px(self) -> float:
        """Pixels lit together with an extracted pixel by construction: its tile (tiled
        families), else none; what the realised fill leaves out of each trial's lit fraction."""
        return self.fill_model.own_area_px

    @property
    def correlation_radius_px(self) -> int | None:
        """How far (Chebyshev, px) a correlated family's lit state depends on a pixel's (None
        for the others: a tile's own extent, or nothing): its hot spot reaches that far."""
        return self._correlation_radius_px

    @property
    def fill_model(self) -> FillModel:
        """What an off-plane point's rays see of each trial (``engine.patterns.fill_model``):
        the family's own model; for a correlated family (sinuous, random tiles) its own areas
        measured from its first trials (at most ``FILL_MODEL_TRIALS``, once); else the
        pixel's tile (tiled families) or nothing."""
        if self._fill_model is None and self._correlation_radius_px is not None:
            count = min(self._trials, FILL_MODEL_TRIALS)
            self._fill_model = measured_fill_model((self.trial(t) for t in range(count)),
                                                   radius_px=self._correlation_radius_px)
        if self._fill_model is not None:
            return self._fill_model
        return FillModel(float(self.grid.tile_px) ** 2 if self.grid is not None else 0.0)

    def _check(self, t: int) -> int:
        if not 0 <= t < self._trials:
            raise SacError(f"trial {t} is out of range for a sequence of {self._trials} trials")
        return int(t)

    def tile_row(self, t: int) -> np.ndarray:
        """bool (n_tiles,): the tiles lit in trial ``t`` (tiled families only)."""
        if self._tile_row is None:
            raise SacError(f"the {self.family} family has no tile matrix")
        return self._tile_row(self._check(t))

    def tile_matrix(self) -> np.ndarray:
        """bool (trials, n_tiles): the paper's N x T matrix (tiled families only)."""
        return np.stack([self.tile_row(t) for t in range(self._trials)])

    def trial(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Masks of trial ``t``.

        Returns
        -------
        lit : bool (rows, cols), where the projectors light the plane (margins included).
        extract : bool (rows, cols), where trial ``t`` is extracted; ``extract <= lit``.
        """
        t = self._check(t)
        if self._tile_row is not None:
            offset = (0, 0) if self.offsets_rc is None else self.offsets_rc[t]
            lit, extract = self.grid.render(self._tile_row(t), offset_rc=offset)
            return (lit, freeform.erode(lit, self._margin_px)) if self._erode_extract else (lit, extract)
        if self._masks is not None:
            return self._masks(t)
        lit = self._matte >= 0.5
        return lit, freeform.erode(lit, self._margin_px)

    def image(self, t: int) -> np.ndarray:
        """float32 (rows, cols) in [0, 1]: what trial ``t`` projects (the matte's own values,
        else the lit mask as 0/1)."""
        if self._matte is not None:
            self._check(t)
            return self._matte
        return self.trial(t)[0].astype(np.float32)

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        return (self.trial(t) for t in range(self._trials))

    def __repr__(self) -> str:
        return f"PatternSequence({self.family!r}, trials={self._trials}, shape_rc={self.shape_rc})"

    @staticmethod
    def from_params(params: dict) -> "PatternSequence":
        """``from_params`` (the module's): the sequence ``params`` describe."""
        return from_params(params)


#: Tiled families whose grid is shifted per trial unless ``grid_offsets="fixed"``: a random
#: design keeps its statistics under any shift; the permuted design shifts per set of trials
#: that lights every tile equally often (``designs.permuted_design(in_sets=True)``). Scan,
#: multispot and Hadamard stay fixed: their N is the design's own (one tile, spot lattice or
#: S-matrix per trial), and any shift within it leaves pixels extracted 0 or 2 times instead of
#: once (scan, multispot) or breaks the exact column overlap (Hadamard); ``grid_offsets=
#: "random"`` still shifts them on request.
SHIFTED_BY_DEFAULT = ("pseudo-random", "permuted", "designed")
GRID_OFFSETS = ("random", "fixed")


def generate(family: str, *, shape_rc, trials: int | None = None, tile_px: int = 8,
             margin_px: int = 0, fill: float = 0.5, seed: int = 0, grid_offsets: str | None = None,
             **options) -> PatternSequence:
    """Build a pattern sequence on a reference grid of ``shape_rc``.

    Parameters
    ----------
    family : one of ``FAMILIES``: "scan" (algorithm 1, N = T), "multispot" (Nipkow-disk scan,
        option ``spacing_tiles``, N = spacing**2), "pseudo-random", "permuted" (balanced block
        design + swaps; options ``mix_rounds``, ``greedy_swaps``), "random-tiles", "sinuous"
        (option ``blur_px``), "hadamard" (S-matrix, N = 2**k - 1 >= T), "flood", "dark",
        "mask" (a matte: option ``mask`` array or ``mask_path``).
    shape_rc : (rows, cols) of the reference grid.
    trials : N; None picks the family's own count (T for scan, 1 for flood/dark/mask, 16 for
        the random families).
    tile_px, margin_px : tile side and the margin removed on each side for extraction.
    fill : lit fraction per trial, in (0, 1) (random families; others have their own).
    seed : int >= 0; same seed, same patterns.
    grid_offsets : tiled families: "random" shifts the tile grid per trial (stratified
        offsets, ``engine.patterns.grid.grid_shifts``) so that every pixel, margins included,
        is extracted in some trials; "fixed" keeps the grid at the origin. Default: random for
        ``SHIFTED_BY_DEFAULT``, else fixed.
    """
    row = family_row(family)
    shape_rc = check_shape_rc(shape_rc)
    if trials is not None:  # rendered lazily; the permuted family's N x T matrix is checked below
        trials = int(check_number(trials, name="trials", low=1, high=10**7, integer=True))
    known = {o.name for o in row.options}
    unknown = set(options) - known
    if unknown:
        raise SacError(f"option {sorted(unknown)[0]!r} does not apply to the {family} family")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SacError(f"seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    if grid_offsets is None:
        grid_offsets = "random" if family in SHIFTED_BY_DEFAULT else "fixed"
    if grid_offsets not in GRID_OFFSETS:
        raise SacError(f"grid_offsets {grid_offsets!r} must be one of {', '.join(GRID_OFFSETS)}")
    if grid_offsets == "random" and not row.tiled:
        raise SacError(f"grid_offsets='random' applies to the tiled families ({', '.join(TILED)})")
    shifted = grid_offsets == "random"
    # a scan over several passes shifts its grid per pass (``families._passes``)
    passes = scan_passes(options) if "passes" in known else 1
    grid = TileGrid(shape_rc, check_positive_int(tile_px, "tile_px"), margin_px,
                    shifted=shifted or passes > 1)
    if row.uses_fill:
        fill = check_fill(fill)
    params = {"family": family, "shape_rc": list(shape_rc), "tile_px": grid.tile_px,
              "margin_px": int(margin_px), "seed": seed}
    if row.uses_fill:
        params["fill"] = fill
    build = Build(shape_rc, grid, trials, fill, seed, int(margin_px), options, params)
    n, seq = row.build(build)
    params["trials"] = n
    offsets = seq.pop("offsets_rc", None)   # the family's own (permuted: per set; scan passes)
    if shifted:
        params["grid_offsets"] = "random"  # absent in older plans: their grids were fixed
        if offsets is None:
            offsets = grid_shifts(seed, n, grid.tile_px)
    return PatternSequence(family, params, trials=n, grid=grid if row.tiled else None,
                           offsets_rc=offsets, **build.common, **seq)


def from_params(params: dict) -> PatternSequence:
    """Rebuild a sequence from its ``params`` (e.g. read back from a session's JSON)."""
    if not isinstance(params, dict) or "family" not in params or "shape_rc" not in params:
        raise SacError("pattern params must be a dict with at least 'family' and 'shape_rc'")
    kwargs = dict(params)
    family = kwargs.pop("family")
    if not isinstance(family, str):
        raise SacError(f"pattern params: family must be a name, got {family!r}")
    kwargs.setdefault("grid_offsets", "fixed")  # plans from before shifted grids
    return generate(family, **kwargs)


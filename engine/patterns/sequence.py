"""Lazy pattern sequences on the reference grid, and the one entry point ``generate``.

A ``PatternSequence`` keeps only its parameters (and, for the randomly permuted tiling, its
N x T tile matrix) and renders trial ``t`` on demand, so a 1000-trial acquisition holds one
trial's images at a time. ``params`` is JSON-ready and ``from_params(params)`` rebuilds the
same sequence (patterns are deterministic per seed).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from engine.errors import SacError
from engine.storage.limits import check_memory, check_number
from engine.patterns import designs, freeform
from engine.patterns.grid import TileGrid, check_positive_int, check_shape_rc

#: Families whose trials light whole cells of a tile grid (they have a tile matrix).
TILED = ("scan", "multispot", "pseudo-random", "permuted", "hadamard")
FAMILIES = TILED + ("random-tiles", "sinuous", "flood", "dark", "mask")
_USES_FILL = ("pseudo-random", "permuted", "random-tiles", "sinuous")
_OPTIONS = {"multispot": {"spacing_tiles"}, "permuted": {"mix_rounds", "greedy_swaps"},
            "sinuous": {"blur_px"}, "mask": {"mask", "mask_path"}}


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
                 margin_px: int = 0):
        self.family, self.params, self.shape_rc = family, params, tuple(shape_rc)
        self.fill, self.grid = float(fill), grid
        self._trials, self._tile_row, self._masks, self._matte = trials, tile_row, masks, matte
        self._margin_px = margin_px
        self.is_binary = matte is None or bool(np.all((matte == 0) | (matte == 1)))

    def __len__(self) -> int:
        return self._trials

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
            return self.grid.render(self._tile_row(t))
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


def _check_fill(fill) -> float:
    try:
        fill = float(fill)
    except (TypeError, ValueError):
        raise SacError(f"fill must be a number in (0, 1), got {fill!r}") from None
    if not 0.0 < fill < 1.0:
        raise SacError(f"fill must be strictly between 0 and 1, got {fill}")
    return fill


def _exact_trials(family: str, trials, natural: int, what: str) -> int:
    if trials is None:
        return natural
    trials = check_positive_int(trials, "trials")
    if trials != natural:
        raise SacError(f"trials={trials} but the {family} family needs exactly {natural} "
                       f"({what}); omit trials or change tile_px")
    return trials


def load_matte(mask=None, mask_path=None, *, shape_rc) -> np.ndarray:
    """A matte as float32 (rows, cols) in [0, 1], from an array or an image / .npy file.

    Integer images are scaled by their dtype's maximum; float arrays must already lie in
    [0, 1].
    """
    if (mask is None) == (mask_path is None):
        raise SacError("the mask family needs exactly one of mask (an array) or mask_path")
    if mask_path is not None:
        path = Path(mask_path)
        if not path.is_file():
            raise SacError(f"mask_path {str(path)!r} does not exist")
        mask = np.load(path) if path.suffix == ".npy" else cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if mask is None:
            raise SacError(f"mask_path {str(path)!r} is not a readable image")
        if mask.ndim == 3:
            mask = mask[..., :3].mean(axis=2).astype(mask.dtype)
    mask = np.asarray(mask)
    if mask.dtype == bool:
        mask = mask.astype(np.float32)
    elif np.issubdtype(mask.dtype, np.integer):
        mask = mask.astype(np.float32) / np.iinfo(mask.dtype).max
    mask = mask.astype(np.float32)
    if mask.shape != tuple(shape_rc):
        raise SacError(f"mask has shape {mask.shape}, expected the reference grid {tuple(shape_rc)}")
    if not np.all(np.isfinite(mask)) or mask.min() < 0.0 or mask.max() > 1.0:
        raise SacError("mask values must lie in [0, 1]")
    return mask


def generate(family: str, *, shape_rc, trials: int | None = None, tile_px: int = 8,
             margin_px: int = 0, fill: float = 0.5, seed: int = 0, **options) -> PatternSequence:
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
    """
    if family not in FAMILIES:
        raise SacError(f"unknown pattern family {family!r} (expected one of {', '.join(FAMILIES)})")
    shape_rc = check_shape_rc(shape_rc)
    if trials is not None:  # rendered lazily; the permuted family's N x T matrix is checked below
        trials = int(check_number(trials, name="trials", low=1, high=10**7, integer=True))
    unknown = set(options) - _OPTIONS.get(family, set())
    if unknown:
        raise SacError(f"option {sorted(unknown)[0]!r} does not apply to the {family} family")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SacError(f"seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    grid = TileGrid(shape_rc, check_positive_int(tile_px, "tile_px"), margin_px)
    if family in _USES_FILL:
        fill = _check_fill(fill)
    params = {"family": family, "shape_rc": list(shape_rc), "tile_px": grid.tile_px,
              "margin_px": int(margin_px), "seed": seed}
    if family in _USES_FILL:
        params["fill"] = fill
    T = grid.n_tiles
    common = dict(shape_rc=shape_rc, margin_px=int(margin_px))

    if family in ("pseudo-random", "permuted", "random-tiles", "sinuous"):
        n = 16 if trials is None else check_positive_int(trials, "trials")
    elif family in ("flood", "dark", "mask"):
        n = 1 if trials is None else check_positive_int(trials, "trials")

    if family == "scan":
        n = _exact_trials(family, trials, T, "one per tile")
        seq = dict(tile_row=partial(designs.scan_row, n_tiles=T), fill=1.0 / T)
    elif family == "multispot":
        s = check_positive_int(options.get("spacing_tiles", 4), "spacing_tiles")
        if s > min(grid.grid_rc):
            raise SacError(f"spacing_tiles={s} exceeds the tile grid {grid.grid_rc[0]}x"
                           f"{grid.grid_rc[1]}")
        params["spacing_tiles"] = s
        n = _exact_trials(family, trials, s * s, "spacing_tiles squared")
        seq = dict(tile_row=partial(designs.multispot_row, grid_rc=grid.grid_rc, spacing_tiles=s),
                   fill=1.0 / (s * s))
    elif family == "hadamard":
        natural = 2 ** int(np.ceil(np.log2(T + 1))) - 1
        n = natural if trials is None else check_positive_int(trials, "trials")
        designs.check_s_matrix_order(n, T)
        seq = dict(tile_row=partial(designs.s_matrix_row, order=n, n_tiles=T),
                   fill=(n + 1) / (2.0 * n))
    elif family == "pseudo-random":
        seq = dict(tile_row=partial(designs.pseudo_random_row, seed, n_tiles=T, fill=fill),
                   fill=fill)
    elif family == "permuted":
        swaps = {k: None if options.get(k) is None else
                 int(check_number(options[k], name=k, low=0, high=10**6, integer=True))
                 for k in ("mix_rounds", "greedy_swaps")}
        params.update({k: v for k, v in swaps.items() if v is not None})
        check_memory(4.0 * n * T, what=f"a permuted design of {n} trials x {T} tiles")
        matrix = designs.permuted_design(n, T, fill, seed=seed, **swaps)
        matrix.setflags(write=False)
        seq = dict(tile_row=matrix.__getitem__, fill=float(matrix[0].mean()))
    elif family == "random-tiles":
        seq = dict(masks=partial(freeform.random_tiles_masks, seed, tile_px=grid.tile_px,
                                 fill=fill, **common), fill=fill)
    elif family == "sinuous":
        blur = options.get("blur_px")
        if blur is not None:
            blur = float(check_number(blur, name="blur_px", positive=True, high=1000.0, unit="px"))
            params["blur_px"] = blur
        count = round(fill * shape_rc[0] * shape_rc[1])
        seq = dict(masks=partial(freeform.sinuous_masks, seed, tile_px=grid.tile_px, fill=fill,
                                 blur_px=blur, **common), fill=count / (shape_rc[0] * shape_rc[1]))
    elif family in ("flood", "dark"):
        value = np.float32(family == "flood")
        seq = dict(matte=np.full(shape_rc, value, np.float32), fill=float(value))
    else:  # mask
        matte = load_matte(options.get("mask"), options.get("mask_path"), shape_rc=shape_rc)
        matte.setflags(write=False)
        if options.get("mask_path") is not None:
            params["mask_path"] = str(options["mask_path"])
        else:
            params["mask"] = matte.tolist()
        seq = dict(matte=matte, fill=float(matte.mean()))
    params["trials"] = n
    return PatternSequence(family, params, trials=n, grid=grid if family in TILED else None,
                           **common, **seq)


def from_params(params: dict) -> PatternSequence:
    """Rebuild a sequence from its ``params`` (e.g. read back from a session's JSON)."""
    if not isinstance(params, dict) or "family" not in params or "shape_rc" not in params:
        raise SacError("pattern params must be a dict with at least 'family' and 'shape_rc'")
    kwargs = dict(params)
    family = kwargs.pop("family")
    if not isinstance(family, str):
        raise SacError(f"pattern params: family must be a name, got {family!r}")
    return generate(family, **kwargs)


PatternSequence.from_params = staticmethod(from_params)

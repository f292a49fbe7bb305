"""The pattern families, registered in one table: name -> generator, parameters, limits.

``generate`` (``engine.patterns.sequence``) looks the family up here and calls its ``build``;
``sac patterns`` takes its family choices and family options from here, the GUI its
acquisition families and their descriptions, and ``docs/patterns.md`` shows the table's
``trials`` / ``lit`` / ``fill`` columns (``tests/patterns/test_pattern_families.py`` checks
that the note and the table agree).

A builder takes a :class:`Build` (the checked common parameters) and returns ``(n, sequence)``:
the trial count and the keyword arguments of ``PatternSequence`` that render the trials
(``tile_row``, ``masks`` or ``matte``, and ``fill``). It records the options it uses in
``build.params``, so ``from_params(params)`` rebuilds the same sequence.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np

from engine.errors import SacError
from engine.storage.images import read_image, read_npy
from engine.storage.limits import check_memory, check_number
from engine.patterns import codes, designs, freeform
from engine.patterns.fill_model import FillModel
from engine.patterns.grid import TileGrid, check_positive_int, lattice_shifts

RANDOM_DEFAULT_TRIALS = 16  # the random families' N when none is asked for


@dataclass(frozen=True)
class Option:
    """A family-specific parameter.

    ``kind`` is "int", "float", "matte", "pair" (two ints), "flag" (a bool) or "record" (JSON
    kept in the params, not read by the builder); ``low``/``high`` (and ``positive``: > 0) the limits
    ``generate`` and ``sac patterns`` enforce; ``cli`` its flag there (None: not on the command
    line); ``help`` one line.
    """

    name: str
    kind: str
    help: str
    low: float | None = None
    high: float | None = None
    cli: str | None = None
    unit: str | None = None
    positive: bool = False

    def value(self, options: dict):
        """The checked value of this option in ``options``, or None when not given."""
        if options.get(self.name) is None:
            return None
        return check_number(options[self.name], name=self.name, low=self.low, high=self.high,
                            positive=self.positive, integer=self.kind == "int", unit=self.unit or "")


@dataclass
class Build:
    """What every builder gets: the checked common parameters and the params to record."""

    shape_rc: tuple[int, int]
    grid: TileGrid
    trials: int | None
    fill: float
    seed: int
    margin_px: int
    options: dict
    params: dict = field(default_factory=dict)

    @property
    def common(self) -> dict:
        return dict(shape_rc=self.shape_rc, margin_px=self.margin_px)


@dataclass(frozen=True)
class Family:
    """One row of the table.

    name : the family's name in ``generate``, the CLI and the GUI.
    summary : one line for help texts and tool tips.
    trials, lit, fill : what the docs' table says of its trial count N, its lit / extracted
        masks and its lit fraction.
    build : ``Build -> (n, PatternSequence keyword arguments)``.
    tiled : trials light whole cells of the tile grid (a tile matrix exists).
    uses_fill : the ``fill`` argument sets its lit fraction (checked in (0, 1), recorded).
    acquisition : it can drive a confocal acquisition (flood, dark, mask are single frames).
    options : its own parameters beyond the common ones.
    """

    name: str
    summary: str
    trials: str
    lit: str
    fill: str
    build: Callable[[Build], tuple[int, dict]]
    tiled: bool = False
    uses_fill: bool = False
    acquisition: bool = True
    options: tuple[Option, ...] = ()

    def doc_row(self) -> str:
        """Its row of the family table in ``docs/patterns.md``."""
        return f"| `{self.name}` | {self.trials} | {self.lit} | {self.fill} |"


def check_fill(fill) -> float:
    try:
        fill = float(fill)
    except (TypeError, ValueError):
        raise SacError(f"fill must be a number in (0, 1), got {fill!r}") from None
    if not 0.0 < fill < 1.0:
        raise SacError(f"fill must be strictly between 0 and 1, got {fill}")
    return fill


def _exact_trials(b: Build, family: str, natural: int, what: str) -> int:
    if b.trials is None:
        return natural
    trials = check_positive_int(b.trials, "trials")
    if trials != natural:
        raise SacError(f"trials={trials} but the {family} family needs exactly {natural} "
                       f"({what}); omit trials or change tile_px")
    return trials


def _any_trials(b: Build, default: int) -> int:
    return default if b.trials is None else check_positive_int(b.trials, "trials")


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
        mask = read_npy(path, what="mask") if path.suffix == ".npy" else read_image(path, what="mask")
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


# Options with limits, and the builders ----------------------------------------------------
SPACING_TILES = Option("spacing_tiles", "int", "multispot: lattice pitch, tiles", low=1, high=4096,
                       cli="--spacing-tiles")
MIX_ROUNDS = Option("mix_rounds", "int", "permuted: rounds of balance-keeping random swaps",
                    low=0, high=10**6)
GREEDY_SWAPS = Option("greedy_swaps", "int", "permuted: greedy 4-entry swaps kept when they lower "
                                             "the tile correlations", low=0, high=10**6)
PASSES = Option("passes", "int", "scan, multispot: the scan repeated with its tile grid shifted "
                "along the diagonal by tile/passes; 3 extract every pixel, margins included, "
                "when 6 margins fit in a tile", low=1, high=16, cli="--passes")
BLUR_PX = Option("blur_px", "float", "sinuous: Gaussian sigma, px", high=1000.0, positive=True,
                 cli="--blur-px", unit="px")


def scan_passes(options: dict) -> int:
    """The checked ``passes`` option of the scanning families (1 when not given)."""
    passes = PASSES.value(options)
    return 1 if passes is None else int(passes)


def _passes(b: Build, family: str, natural: int, what: str, row: Callable) -> tuple[int, dict]:
    """A scan of ``natural`` trials repeated over ``passes`` positions of its grid: pass ``i``
    shifted by ``round(i tile / passes)`` along both axes. Each pass extracts a pixel unless it
    falls in a margin band (2 margin_px wide about a tile edge); the bands of the passes are
    disjoint when ``2 margin_px passes <= tile_px``, so with 3 passes a pixel missed by one pass
    along its rows and by another along its columns is extracted by the third."""
    passes = scan_passes(b.options)
    n = _exact_trials(b, family, natural * passes, f"{what}, times passes={passes}")
    seq = dict(tile_row=lambda t: row(t % natural))
    if passes > 1:
        b.params["passes"] = passes
        shift = np.round(np.arange(passes) * b.grid.tile_px / passes).astype(int)
        seq["offsets_rc"] = np.repeat(np.stack([shift, shift], axis=1), natural, axis=0)
    return n, seq


def _scan(b: Build):
    T = b.grid.n_tiles
    n, seq = _passes(b, "scan", T, "one per tile", partial(designs.scan_row, n_tiles=T))
    return n, dict(seq, fill=1.0 / T)


def _multispot(b: Build):
    s = check_positive_int(b.options.get("spacing_tiles", 4), "spacing_tiles")
    if s > min(b.grid.grid_rc):
        raise SacError(f"spacing_tiles={s} exceeds the tile grid {b.grid.grid_rc[0]}x"
                       f"{b.grid.grid_rc[1]}")
    b.params["spacing_tiles"] = s
    n, seq = _passes(b, "multispot", s * s, "spacing_tiles squared",
                     partial(designs.multispot_row, grid_rc=b.grid.grid_rc, spacing_tiles=s))
    # every s x s window of tiles holds one lit tile in every trial; at its own spacing an
    # off-plane point's rays stay in its window (docs/estimators.md)
    tile_area = float(b.grid.tile_px) ** 2
    return n, dict(seq, fill=1.0 / (s * s),
                   fill_model=FillModel(tile_area, s * s * tile_area, tile_area))


def _hadamard(b: Build):
    T = b.grid.n_tiles
    n = _any_trials(b, 2 ** int(np.ceil(np.log2(T + 1))) - 1)
    designs.check_s_matrix_order(n, T)
    return n, dict(tile_row=partial(designs.s_matrix_row, order=n, n_tiles=T),
                   fill=(n + 1) / (2.0 * n))


def _pseudo_random(b: Build):
    return (_any_trials(b, RANDOM_DEFAULT_TRIALS),
            dict(tile_row=partial(designs.pseudo_random_row, b.seed, n_tiles=b.grid.n_tiles,
                                  fill=b.fill), fill=b.fill))


def permuted_set_trials(trials: int, n_tiles: int, fill: float, tile_px: int) -> int:
    """Trials per set of a shifted permuted design: the fill's denominator n (the most sets,
    the finest stratification of the offsets)."""
    return designs.fill_denominator(fill, trials=trials, n_tiles=n_tiles)


def _permuted(b: Build):
    n = _any_trials(b, RANDOM_DEFAULT_TRIALS)
    swaps = {o.name: o.value(b.options) for o in (MIX_ROUNDS, GREEDY_SWAPS)}
    b.params.update({k: v for k, v in swaps.items() if v is not None})
    check_memory(4.0 * n * b.grid.n_tiles, what=f"a permuted design of {n} trials x {b.grid.n_tiles} tiles")
    set_trials = permuted_set_trials(n, b.grid.n_tiles, b.fill, b.grid.tile_px) if b.grid.shifted else None
    matrix = designs.permuted_design(n, b.grid.n_tiles, b.fill, seed=b.seed, set_trials=set_trials,
                                     **swaps)
    matrix.setflags(write=False)
    seq = dict(tile_row=matrix.__getitem__, fill=float(matrix.mean()))
    if set_trials:
        # one grid offset per set of trials that lights every tile equally often
        # (``permuted_design(set_trials=)``); the sets' offsets are lattice cosets, then
        # transversals, so that few sets still reach every pixel (``lattice_shifts``)
        sets = n // set_trials
        seq["offsets_rc"] = lattice_shifts(b.seed, sets, b.grid.tile_px, b.margin_px)[np.arange(n) % sets]
    return n, seq


COLOURS = Option("colours", "int", "designed: colours of the lattice colouring (<= code_order - 1)",
                 low=1, high=codes.MAX_ORDER - 1)
CODE_ORDER = Option("code_order", "int", "designed: Hadamard order of one set of trials",
                    low=4, high=codes.MAX_ORDER)
COLOUR_STEP = Option("colour_step", "pair", "designed: tile (r, c) has colour (a r + b c) mod colours")
EXTRACT_MARGINS = Option("extract_margins", "flag", "designed, one set: extract margin pixels "
                                                   "where the neighbouring tile is lit too")
DESIGN = Option("design", "record", "designed: what it was designed for (rig, depth range, "
                                    "prediction), recorded for the session")


def _designed(b: Build):
    if b.fill != 0.5:
        raise SacError(f"the designed family lights half the tiles (Hadamard columns); "
                       f"fill={b.fill} must be 0.5")
    colours = COLOURS.value(b.options)
    if colours is None:
        raise SacError("the designed family needs its colouring: colours and colour_step "
                       "(engine.patterns.designer.design_for_rig gives them for a rig)")
    step = b.options.get("colour_step")
    try:
        step = [int(v) for v in step]
        if len(step) != 2 or min(step) < 0:
            raise ValueError
    except (TypeError, ValueError):
        raise SacError(f"colour_step must be two integers >= 0, got {step!r}") from None
    order = CODE_ORDER.value(b.options)
    n = _any_trials(b, codes.smallest_order(int(colours)) or 0)
    check_memory(float(n) * int(colours), what=f"a designed code of {n} trials x {colours} colours")
    row, order, sets = codes.designed_rows(b.seed, grid_rc=b.grid.grid_rc, trials=n,
                                           colours=int(colours), step_rc=step,
                                           order=None if order is None else int(order))
    b.params.update(colours=int(colours), colour_step=step, code_order=order)
    if isinstance(b.options.get("design"), dict):
        b.params["design"] = b.options["design"]
    # one grid offset per set: within a set every pixel stays in one tile, so the overlaps
    # of the code hold set by set. One set cannot move, so its margins are never extracted
    # (the overlaps exact everywhere else), unless ``extract_margins`` extracts them where
    # the tile across the edge is lit too (the lit mask eroded by the margin: every pixel but
    # a few corners, the overlaps there triple products, not exact).
    eroded = bool(b.options.get("extract_margins", False))
    if eroded:
        b.params["extract_margins"] = True
    # what an off-plane point's rays see: every tile of another colour lit in exactly half of a
    # pixel's extracted trials and of its dark ones (the columns' orthogonality); the trial's
    # lit count would add the pixel's own colour class, lit with it (a bias of about -F/(2K))
    seq = dict(tile_row=row, fill=0.5, erode_extract=eroded and sets == 1 and b.margin_px > 0,
               fill_model=FillModel(float(b.grid.tile_px) ** 2, rays_fill=0.5))
    if b.grid.shifted:
        offsets = (lattice_shifts(b.seed, sets, b.grid.tile_px, b.margin_px) if sets > 1
                   else np.zeros((1, 2), np.int64))
        seq["offsets_rc"] = np.repeat(offsets, order, axis=0)
    return n, seq


def _random_tiles(b: Build):
    return (_any_trials(b, RANDOM_DEFAULT_TRIALS),
            dict(masks=partial(freeform.random_tiles_masks, b.seed, tile_px=b.grid.tile_px,
                               fill=b.fill, **b.common), fill=b.fill,
                 # a tile through a pixel reaches at most a tile away
                 correlation_radius_px=b.grid.tile_px))


def _sinuous(b: Build):
    blur = BLUR_PX.value(b.options)
    if blur is not None:
        blur = float(blur)
        b.params["blur_px"] = blur
    rows, cols = b.shape_rc
    count = freeform.lit_count(b.fill, b.shape_rc)
    sigma = b.grid.tile_px / 2.0 if blur is None else blur
    return (_any_trials(b, RANDOM_DEFAULT_TRIALS),
            dict(masks=partial(freeform.sinuous_masks, b.seed, tile_px=b.grid.tile_px,
                               fill=b.fill, blur_px=blur, **b.common), fill=count / (rows * cols),
                 # the field at a pixel mixes the tile values within a tile and 4 sigma of it
                 correlation_radius_px=sinuous_radius_px(b.grid.tile_px, sigma)))


def sinuous_radius_px(tile_px: int, blur_px: float) -> int:
    """How far a sinuous pattern's lit state depends on a pixel's (tile + 4 sigma): beyond,
    its conditional lit probability is flat (docs/estimators.md: +0.19 over the fill one tile
    away, +0.016 at two, within +-0.003 from three, for 8 px tiles and sigma 4)."""
    return int(np.ceil(tile_px + 4.0 * blur_px))


def _constant(value: float, b: Build):
    return _any_trials(b, 1), dict(matte=np.full(b.shape_rc, np.float32(value), np.float32),
                                   fill=float(value))


def _mask(b: Build):
    matte = load_matte(b.options.get("mask"), b.options.get("mask_path"), shape_rc=b.shape_rc)
    matte.setflags(write=False)
    if b.options.get("mask_path") is not None:
        b.params["mask_path"] = str(b.options["mask_path"])
    else:
        b.params["mask"] = matte.tolist()
    return _any_trials(b, 1), dict(matte=matte, fill=float(matte.mean()))


# The table ---------------------------------------------------------------------------------
_TABLE = (
    Family("scan", "algorithm 1: one tile per trial, row-major",
           "T × `passes` (one tile per trial, row-major; pass i shifted by i·tile/passes)",
           "tile / tile shrunk by margin", "1/T",
           _scan, tiled=True, options=(PASSES,)),
    Family("multispot", "Nipkow-disk scan: a lattice of tiles lit together",
           "s² × `passes` (`spacing_tiles` s); tile (i,j) lit in trial (i%s)s + j%s of each pass",
           "same", "1/s²",
           _multispot, tiled=True, options=(SPACING_TILES, PASSES)),
    Family("pseudo-random", "a coin of probability fill per tile and trial",
           "any (default 16)", "coin of probability `fill` per tile and trial", "`fill`",
           _pseudo_random, tiled=True, uses_fill=True),
    Family("permuted", "randomly permuted tiling: balanced block design plus swaps",
           "multiple of n for fill m/n; T a multiple of n too", "balanced block design + swaps",
           "m/n exactly", _permuted, tiled=True, uses_fill=True, options=(MIX_ROUNDS, GREEDY_SWAPS)),
    Family("designed", "for the rig: colliding tiles get orthogonal Hadamard columns",
           "sets x a Hadamard order > colours (4, 8, 12, 16, 20, 24, 32, ...)",
           "lattice colouring of the tiles, a Hadamard column per colour (sac patterns --design rig)",
           "1/2 exactly", _designed, tiled=True, options=(COLOURS, COLOUR_STEP, CODE_ORDER, EXTRACT_MARGINS, DESIGN)),
    Family("random-tiles", "tiles at random positions until the fill is reached",
           "any", "tiles at random positions until the fill is reached / union of shrunk tiles",
           "`fill` (overshoot < one tile)", _random_tiles, uses_fill=True),
    Family("sinuous", "blurred random tile values, thresholded to the fill",
           "any", "random tile values, Gaussian blur (`blur_px`, default tile/2), top "
                  "`round(f·size)` pixels / lit eroded by margin", "exact",
           _sinuous, uses_fill=True, options=(BLUR_PX,)),
    Family("hadamard", "cyclic S-matrix rows from an m-sequence",
           "2^k − 1 ≥ T, k ≤ 16 (cyclic S-matrix from an m-sequence, first T columns)",
           "row t: a window of the m-sequence", "(N+1)/2N", _hadamard, tiled=True),
    Family("flood", "every projector fully on", "any (default 1)", "all", "1",
           partial(_constant, 1.0), acquisition=False),
    Family("dark", "every projector off", "any (default 1)", "none", "0",
           partial(_constant, 0.0), acquisition=False),
    Family("mask", "a matte: image(t) is the matte, lit where it is >= 0.5",
           "any (default 1)", "a matte (`mask=` array or `mask_path=`): `image(t)` is the matte, "
                              "lit = matte ≥ 0.5", "mean of matte", _mask, acquisition=False,
           options=(Option("mask", "matte", "mask: the matte as an array"),
                    Option("mask_path", "matte", "mask family: matte image or .npy", cli="--mask"))),
)

REGISTRY: dict[str, Family] = {f.name: f for f in _TABLE}
#: Families whose trials light whole cells of a tile grid (they have a tile matrix).
TILED = tuple(f.name for f in _TABLE if f.tiled)
FAMILIES = TILED + tuple(f.name for f in _TABLE if not f.tiled)
#: Families that can drive a confocal acquisition.
ACQUISITION_FAMILIES = tuple(name for name in FAMILIES if REGISTRY[name].acquisition)


def family(name: str) -> Family:
    """The table's row for ``name`` (``SacError`` naming the families otherwise)."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise SacError(f"unknown pattern family {name!r} (expected one of {', '.join(FAMILIES)})") from None


def cli_options() -> list[tuple[Family, Option]]:
    """The family options ``sac patterns`` offers, in table order, each once (with the first
    family that has it: ``passes`` is the scan's and the multispot's)."""
    seen: dict[str, tuple[Family, Option]] = {}
    for f in _TABLE:
        for o in f.options:
            if o.cli and o.name not in seen:
                seen[o.name] = (f, o)
    return list(seen.values())

"""Patterns not bound to a tile grid: randomly placed tiles and sinuous patterns.

Both break up the aliasing of a fixed tiling (paper section 4.1, figure 7 c-d). Each trial is
drawn from its own generator, so trial ``t`` renders alone, in any order.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.patterns.designs import trial_rng


def random_tiles_masks(seed: int, t: int, *, shape_rc: tuple[int, int], tile_px: int,
                       margin_px: int, fill: float) -> tuple[np.ndarray, np.ndarray]:
    """Tiles dropped at uniform random positions, overlapping, until ``fill`` is reached.

    Positions range over every placement that touches the grid (tiles may hang over the
    edge), so each pixel is equally likely to be covered. The final fill exceeds ``fill`` by
    less than one tile's area.

    Returns
    -------
    lit : bool (rows, cols), the union of the tiles.
    extract : bool (rows, cols), the union of the tiles shrunk by ``margin_px``.
    """
    rows, cols = shape_rc
    rng = trial_rng(seed, t, stream=1)
    lit = np.zeros(shape_rc, bool)
    extract = np.zeros(shape_rc, bool)
    target = lit_count(fill, shape_rc)
    covered = 0
    inner = tile_px - margin_px
    while covered < target:
        # Draw in batches sized by the Poisson coverage estimate: Python loops, few RNG calls.
        batch = max(16, int(-np.log1p(-min(fill, 0.999)) * rows * cols / tile_px ** 2 / 4))
        r0s = rng.integers(-tile_px + 1, rows, size=batch)
        c0s = rng.integers(-tile_px + 1, cols, size=batch)
        for r0, c0 in zip(r0s.tolist(), c0s.tolist()):
            patch = lit[max(r0, 0):r0 + tile_px, max(c0, 0):c0 + tile_px]
            covered += patch.size - int(np.count_nonzero(patch))
            patch[...] = True
            extract[max(r0 + margin_px, 0):max(r0 + inner, 0),
                    max(c0 + margin_px, 0):max(c0 + inner, 0)] = True
            if covered >= target:
                break
    return lit, extract


def lit_count(fill: float, shape_rc: tuple[int, int]) -> int:
    """The number of pixels a fill of ``fill`` lights on a (rows, cols) grid: the fill times
    the pixel count, rounded half to even.

    One carrier for every family that fills to a pixel count: ``fill * rows * cols`` rounds
    differently (0.7 * 15 * 11 = 115.5 -> 116, but 0.7 * 165 = 115.49999999999999 -> 115).
    """
    rows, cols = shape_rc
    return int(round(fill * (rows * cols)))


def sinuous_masks(seed: int, t: int, *, shape_rc: tuple[int, int], tile_px: int,
                  margin_px: int, fill: float, blur_px: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Random tiles blurred with a large Gaussian and cut at the quantile giving ``fill``.

    Uniform random values on a tile grid at a random offset are blurred with a Gaussian of
    standard deviation ``blur_px`` (default ``tile_px / 2``); the ``lit_count(fill, shape_rc)``
    highest pixels are lit, so the fill is exact (ties broken by position). The extraction
    mask is the lit mask eroded by ``margin_px`` (a square of side ``2 margin_px + 1``).

    Returns
    -------
    lit, extract : bool (rows, cols)
    """
    rows, cols = shape_rc
    rng = trial_rng(seed, t, stream=2)
    sigma = float(tile_px) / 2.0 if blur_px is None else float(blur_px)
    grid = rng.random((rows // tile_px + 2, cols // tile_px + 2)).astype(np.float32)
    full_rc = (grid.shape[0] * tile_px, grid.shape[1] * tile_px)
    # The blurred field is band-limited, so blur on a grid `step` times coarser (sigma still
    # >= 2 coarse pixels) and interpolate up: step**2 less work than blurring at full size.
    step = max(1, int(sigma // 2))
    coarse_rc = (-(-full_rc[0] // step), -(-full_rc[1] // step))
    coarse = cv2.resize(grid, coarse_rc[::-1], interpolation=cv2.INTER_NEAREST)
    coarse = cv2.GaussianBlur(coarse, (0, 0), sigmaX=sigma / step, sigmaY=sigma / step,
                              borderType=cv2.BORDER_REFLECT)
    smooth = cv2.resize(coarse, full_rc[::-1], interpolation=cv2.INTER_LINEAR)
    dr, dc = rng.integers(0, tile_px, size=2)
    smooth = smooth[dr:dr + rows, dc:dc + cols].ravel()
    count = lit_count(fill, shape_rc)
    if count == 0:
        lit = np.zeros(rows * cols, bool)
    else:
        # The count-th highest value is the threshold; ties at it are broken by position so
        # that exactly `count` pixels are lit.
        level = np.partition(smooth, rows * cols - count)[rows * cols - count]
        lit = smooth > level
        missing = count - int(np.count_nonzero(lit))
        lit[np.flatnonzero(smooth == level)[:missing]] = True
    lit = lit.reshape(shape_rc)
    return lit, erode(lit, margin_px)


def erode(mask: np.ndarray, margin_px: int) -> np.ndarray:
    """bool (rows, cols): pixels of ``mask`` whose whole (2 margin_px + 1)^2 square is in it.

    The edge of the reference grid does not erode (it is no pattern edge).
    """
    mask = np.ascontiguousarray(mask, bool)
    if margin_px == 0:
        return mask.copy()
    kernel = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
    return cv2.erode(mask.view(np.uint8), kernel).astype(bool)

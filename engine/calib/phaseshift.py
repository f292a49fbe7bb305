"""N-step phase-shift fringes: a dense, sub-pixel projector coordinate per camera pixel.

Trial k (of N >= 3) shows ``I_k = 0.5 + 0.5 cos(2 pi x / period - 2 pi k / N)`` along the
projector's columns (or rows). A camera pixel seeing projector coordinate x records
``a + b cos(phi - 2 pi k / N)``, so ``phi = atan2(sum I_k sin(2 pi k / N), sum I_k cos(2 pi k / N))``
independently of its albedo ``a`` and contrast ``b``. The phase fixes x within one period;
the period index comes from a coarse integer coordinate (Gray codes, ``engine.calib.graycode``)
by rounding, so the coarse code only needs to be right to within half a period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.calib.graycode import GrayCodeMap, decode_gray_code
from engine.errors import SacError

MIN_STEPS = 3
# calibration fringes: 16 projector px per period (a Gray code is right to far better than
# half of it), fringes weaker than 5 % of the mean level are not trusted
PERIOD_PX = 16.0
MIN_MODULATION = 0.05
# the Gray code only has to pick the period (be right within half of it): its three finest
# bits (stripes of 1, 2 and 4 px, the first a defocused projector washes out) are left out
COARSE_DROP_BITS = 3


def check_steps(steps: int) -> int:
    """``steps`` as an int; SacError below three (phase, albedo and contrast per pixel)."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < MIN_STEPS:
        raise SacError(f"phase shifting needs at least {MIN_STEPS} steps (the phase, the albedo and "
                       f"the contrast are three unknowns per pixel), got {steps!r}")
    return int(steps)


def phase_shift_patterns(proj_shape_rc, *, period_px: float, steps: int, axis: str = "cols",
                         dtype: str = "uint8") -> np.ndarray:
    """(steps, rows, cols) fringe patterns in ``dtype``, varying along ``axis``."""
    steps = check_steps(steps)
    if not period_px >= 2:
        raise SacError(f"period_px={period_px}: a fringe period must be at least 2 projector px")
    if axis not in ("cols", "rows"):
        raise SacError(f"axis {axis!r} must be 'cols' or 'rows'")
    rows, cols = proj_shape_rc
    x = np.arange(cols if axis == "cols" else rows, dtype=np.float64)
    top = float(np.iinfo(dtype).max)
    out = []
    for k in range(steps):
        line = 0.5 + 0.5 * np.cos(2 * np.pi * x / period_px - 2 * np.pi * k / steps)
        img = np.broadcast_to(line[None, :] if axis == "cols" else line[:, None], (rows, cols))
        out.append(np.rint(img * top).astype(dtype))
    return np.stack(out)


def decode_phase_shift(captures) -> tuple[np.ndarray, np.ndarray]:
    """Wrapped phase and modulation of N phase-shifted captures.

    Parameters
    ----------
    captures : (N, rows, cols) grey captures of the N fringe patterns, in order, N >= 3.

    Returns
    -------
    (phase (rows, cols) float64 in [0, 2 pi), modulation (rows, cols) float64 = b / a, the
    fringe contrast relative to the mean level: near 0 where the fringes are not seen).
    """
    stack = np.asarray(captures)
    if stack.ndim != 3:
        raise SacError(f"phase-shift captures must be (steps, rows, cols), got shape {stack.shape}")
    n = check_steps(stack.shape[0])
    if not np.all(np.isfinite(stack)):
        raise SacError("phase-shift captures hold non-finite values")
    delta = 2 * np.pi * np.arange(n) / n
    stack = stack.astype(np.float64)
    s = np.tensordot(np.sin(delta), stack, axes=1)
    c = np.tensordot(np.cos(delta), stack, axes=1)
    mean = stack.mean(axis=0)
    phase = np.mod(np.arctan2(s, c), 2 * np.pi)
    with np.errstate(divide="ignore", invalid="ignore"):
        modulation = np.where(mean > 0, 2.0 * np.hypot(s, c) / (n * mean), 0.0)
    return phase, modulation


def unwrap_with_coarse(phase: np.ndarray, coarse_px: np.ndarray, *, period_px: float) -> np.ndarray:
    """Absolute sub-pixel projector coordinate from the wrapped phase and a coarse integer
    coordinate (e.g. Gray-decoded) that is right to within half a period."""
    fine = np.asarray(phase, np.float64) / (2 * np.pi) * period_px
    k = np.rint((np.asarray(coarse_px, np.float64) - fine) / period_px)
    return k * period_px + fine


@dataclass(frozen=True)
class PhaseMap(GrayCodeMap):
    """A dense camera-to-projector map with sub-pixel projector coordinates (Gray code for the
    period, phase within it): a ``GrayCodeMap`` whose ``col_map``/``row_map`` are float64
    projector coordinates (-1 where invalid); ``valid`` where the Gray code decoded and both
    fringe sets were seen."""

    def centroids(self, *, min_count: int = 1, mask: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(proj_cr, cam_cr, counts)`` as ``GrayCodeMap.centroids`` gives them: here every
        camera pixel is its own sub-pixel correspondence (nothing quantised to average)."""
        cam, proj = self.correspondences(mask=mask)
        return proj, cam, np.ones(len(cam), np.int64)


def phase_calibration_patterns(proj_shape_rc, *, steps: int, period_px: float = PERIOD_PX,
                               dtype: str = "uint8") -> np.ndarray:
    """(2 steps, rows, cols): the fringes along the columns, then along the rows."""
    return np.concatenate([phase_shift_patterns(proj_shape_rc, period_px=period_px, steps=steps,
                                                axis=axis, dtype=dtype) for axis in ("cols", "rows")])


def refine_with_phase(code, captures, *, steps: int, period_px: float = PERIOD_PX,
                      min_modulation: float = MIN_MODULATION, name: str = "camera") -> PhaseMap:
    """A Gray-code map made sub-pixel by the captures of :func:`phase_calibration_patterns`.

    ``code`` is the ``GrayCodeMap`` of the same projector region seen by the same camera (a
    coarse one, ``decode_gray_code(..., drop_bits=COARSE_DROP_BITS)``, is enough): its
    coordinates pick the period. Pixels whose fringes are weaker than ``min_modulation``
    (relative to their mean level) or that land outside the projector stay invalid.
    """
    steps = check_steps(steps)
    stack = np.asarray(captures)
    if stack.ndim != 3 or stack.shape[0] != 2 * steps or stack.shape[1:] != code.valid.shape:
        raise SacError(f"{name}: {steps}-step phase shifting needs {2 * steps} captures of "
                       f"{code.valid.shape}, got {stack.shape}")
    phase_c, mod_c = decode_phase_shift(stack[:steps])
    phase_r, mod_r = decode_phase_shift(stack[steps:])
    cols = unwrap_with_coarse(phase_c, code.col_map, period_px=period_px)
    rows = unwrap_with_coarse(phase_r, code.row_map, period_px=period_px)
    rows_p, cols_p = code.proj_shape_rc
    valid = (code.valid & (mod_c >= min_modulation) & (mod_r >= min_modulation)
             & (cols > -0.5) & (cols < cols_p - 0.5) & (rows > -0.5) & (rows < rows_p - 0.5))
    return PhaseMap(np.where(valid, cols, -1.0), np.where(valid, rows, -1.0), valid,
                    tuple(code.proj_shape_rc))


def decode_gray_and_phase(gray_captures, fringe_captures, *, proj_shape_rc, steps: int,
                          min_contrast: int = 5, name: str = "camera") -> PhaseMap:
    """Gray code for the period (its coarse bits only), N-step fringes for the sub-pixel
    coordinate: the calibration's decoder with ``phase_steps``."""
    coarse = decode_gray_code(gray_captures, proj_shape_rc=proj_shape_rc, min_contrast=min_contrast,
                              name=name, drop_bits=COARSE_DROP_BITS)
    return refine_with_phase(coarse, fringe_captures, steps=steps, name=name)

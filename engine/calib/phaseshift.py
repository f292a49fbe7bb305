"""N-step phase-shift fringes: a dense, sub-pixel projector coordinate per camera pixel.

Trial k (of N >= 3) shows ``I_k = 0.5 + 0.5 cos(2 pi x / period - 2 pi k / N)`` along the
projector's columns (or rows). A camera pixel seeing projector coordinate x records
``a + b cos(phi - 2 pi k / N)``, so ``phi = atan2(sum I_k sin(2 pi k / N), sum I_k cos(2 pi k / N))``
independently of its albedo ``a`` and contrast ``b``. The phase fixes x within one period;
the period index comes from a coarse integer coordinate (Gray codes, ``engine.calib.graycode``)
by rounding, so the coarse code only needs to be right to within half a period.
"""

from __future__ import annotations

import numpy as np

from engine.errors import SacError

MIN_STEPS = 3


def _check_steps(steps: int) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < MIN_STEPS:
        raise SacError(f"phase shifting needs at least {MIN_STEPS} steps (the phase, the albedo and "
                       f"the contrast are three unknowns per pixel), got {steps!r}")
    return int(steps)


def phase_shift_patterns(proj_shape_rc, *, period_px: float, steps: int, axis: str = "cols",
                         dtype: str = "uint8") -> np.ndarray:
    """(steps, rows, cols) fringe patterns in ``dtype``, varying along ``axis``."""
    steps = _check_steps(steps)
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
    n = _check_steps(stack.shape[0])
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

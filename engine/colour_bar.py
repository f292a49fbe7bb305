"""A colour bar with units beside a colour-mapped figure (the depth map's preview)."""

from __future__ import annotations

import cv2
import numpy as np

BAR_PX = 16
TICKS = 5


def nice_ticks(lo: float, hi: float, count: int = TICKS) -> np.ndarray:
    """About ``count`` round values (1, 2, 2.5, 5 x 10^n apart) within [lo, hi]."""
    if not hi > lo:
        return np.array([lo])
    raw = (hi - lo) / max(count - 1, 1)
    power = 10.0 ** np.floor(np.log10(raw))
    step = next(m * power for m in (1, 2, 2.5, 5, 10) if m * power >= raw)
    first = np.ceil(lo / step - 1e-9) * step
    return np.arange(first, hi + 1e-9 * step, step)


def with_colour_bar(figure: np.ndarray, lo: float, hi: float, *, unit: str,
                    colormap: int = cv2.COLORMAP_TURBO) -> np.ndarray:
    """``figure`` (rows, cols, 3) uint8 with a labelled colour bar on its right.

    The bar maps ``lo`` (bottom) to ``hi`` (top) through ``colormap`` as the figure did
    (``to_display_u8`` of (value - lo) / (hi - lo)); ticks are labelled in ``unit``.
    """
    rows = figure.shape[0]
    margin = 12  # room for the end labels
    height = max(rows - 2 * margin, 8)
    levels = np.linspace(255, 0, height).astype(np.uint8)[:, None].repeat(BAR_PX, axis=1)
    bar = cv2.applyColorMap(levels, colormap)
    labels = [f"{t + 0.0:g}" for t in nice_ticks(lo, hi)]  # + 0.0: no "-0"
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.38
    text_w = max(cv2.getTextSize(s, font, scale, 1)[0][0] for s in labels + [unit])
    panel = np.full((rows, BAR_PX + text_w + 14, 3), 255, np.uint8)
    panel[margin:margin + height, 4:4 + BAR_PX] = bar
    for value, text in zip(nice_ticks(lo, hi), labels):
        y = margin + int(round((hi - value) / (hi - lo) * (height - 1))) if hi > lo else margin
        cv2.line(panel, (4 + BAR_PX, y), (7 + BAR_PX, y), (0, 0, 0), 1)
        cv2.putText(panel, text, (9 + BAR_PX, y + 4), font, scale, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(panel, unit, (4, margin - 2), font, scale, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([figure, panel], axis=1)

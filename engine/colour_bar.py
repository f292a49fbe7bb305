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


def scale_bar_mm(width_px: int, px_mm: float, *, share: float = 0.2) -> float:
    """A round length (1, 2 or 5 x 10^k mm) near ``share`` of an image ``width_px`` wide."""
    from engine.errors import SacError

    target = width_px * px_mm * share
    if not target > 0:
        raise SacError(f"no scale bar for {width_px} px of {px_mm} mm")
    k = np.floor(np.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10 ** k <= target:
            return float(m * 10 ** k)
    return float(10 ** k)


LABEL_PX = 36  # two lines above each panel: its name, then its range


def contact_sheet(panels: list[tuple[str, np.ndarray, float, float]], *, columns: int | None = None,
                  tile_px: int = 256, px_mm: float | None = None, unit: str = "") -> np.ndarray:
    """A grid of labelled panels, (rows, cols) uint8: each panel's name, the range it is shown
    with ("black 0, white 0.83 <unit>": every panel is stretched to its own levels, so the
    levels are printed), and with ``px_mm`` (mm per image pixel) a scale bar in mm.

    ``panels`` : (name, uint8 image (rows, cols) already scaled black..white, black, white).
    ``columns`` defaults to ceil(sqrt(n)); images are scaled to fit ``tile_px`` (aspect kept).
    """
    columns = int(np.ceil(np.sqrt(len(panels)))) if columns is None else int(columns)
    grid_rows = -(-len(panels) // columns)
    sheet = np.zeros((grid_rows * (tile_px + LABEL_PX), columns * tile_px), np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for k, (name, image, lo, hi) in enumerate(panels):
        zoom = tile_px / max(image.shape[:2])
        size = (max(1, round(image.shape[1] * zoom)), max(1, round(image.shape[0] * zoom)))
        tile = cv2.resize(image, size, interpolation=cv2.INTER_AREA if zoom < 1 else cv2.INTER_NEAREST)
        r, c = divmod(k, columns)
        top, left = r * (tile_px + LABEL_PX), c * tile_px
        sheet[top + LABEL_PX:top + LABEL_PX + tile.shape[0], left:left + tile.shape[1]] = tile
        cv2.putText(sheet, name, (left + 4, top + 15), font, 0.45, 255, 1, cv2.LINE_AA)
        levels = f"black {lo:.3g}, white {hi:.3g}{' ' + unit if unit else ''}"
        cv2.putText(sheet, levels, (left + 4, top + 31), font, 0.38, 190, 1, cv2.LINE_AA)
        if px_mm:
            length_mm = scale_bar_mm(image.shape[1], px_mm)
            bar_px = int(round(length_mm / px_mm * zoom))
            y, x0 = top + LABEL_PX + tile.shape[0] - 8, left + 6
            text = f"{length_mm:g} mm"
            (text_w, text_h), _ = cv2.getTextSize(text, font, 0.38, 1)
            # white bar and label on a black box: readable on a white panel (a matte) too
            cv2.rectangle(sheet, (x0 - 3, y - 9 - text_h), (x0 + max(bar_px, text_w) + 3, y + 5),
                          0, -1)
            cv2.rectangle(sheet, (x0, y - 2), (x0 + bar_px, y + 2), 255, -1)
            cv2.putText(sheet, text, (x0, y - 6), font, 0.38, 255, 1, cv2.LINE_AA)
    return sheet

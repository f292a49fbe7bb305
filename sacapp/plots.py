"""Plots whose tick labels never overlap: the convergence plot, the focus bars, the line
profile.

pyqtgraph always draws every label of its first tick level, however little room the axis has
(the convergence plot's 1-2-5 labels stacked on a 90 px axis, the focus plot's 16 region
numbers ran together in a 330 px dock): ``SparseAxis`` drops a label that would touch one
already placed, first level first, so the labels kept are the coarsest ones that fit.
"""

from __future__ import annotations

import pyqtgraph as pg
from PySide6.QtCore import QRectF

LABEL_GAP_PX = 3  # room kept between two labels


def _full_height(rect: QRectF) -> QRectF:
    """pyqtgraph's label rect is 0.8 of the text's height: grown back, about its centre."""
    extra = rect.height() * 0.25 / 2
    return rect.adjusted(0, -extra, 0, extra)


class SparseAxis(pg.AxisItem):
    """An axis that leaves out the tick labels that would overlap (ticks stay)."""

    def generateDrawSpecs(self, p):
        specs = super().generateDrawSpecs(p)
        if specs is None:
            return None
        axis, ticks, texts = specs
        kept, placed = [], []
        for rect, flags, text in texts:
            room = _full_height(rect).adjusted(-LABEL_GAP_PX, -LABEL_GAP_PX, LABEL_GAP_PX,
                                               LABEL_GAP_PX)
            if any(room.intersects(other) for other in placed):
                continue
            kept.append((rect, flags, text))
            placed.append(_full_height(rect))
        return axis, ticks, kept


def sparse_plot(*, title: str | None = None, **kwargs) -> pg.PlotWidget:
    """A ``PlotWidget`` with sparse left and bottom axes and a small ``title`` (``kwargs`` as
    pyqtgraph's; an axis item given for the top or right would be shown)."""
    plot = pg.PlotWidget(axisItems={side: SparseAxis(side) for side in ("left", "bottom")},
                         **kwargs)
    if title:
        plot.setTitle(title, size="9pt")
    return plot

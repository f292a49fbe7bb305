"""Image views: pyqtgraph ``ImageView`` in (row, col) order, levels kept between frames."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg

pg.setConfigOptions(imageAxisOrder="row-major", antialias=False)


HISTOGRAM_BINS = 64


class _ImageItem(pg.ImageItem):
    """An image item whose histogram has few bins.

    The histogram is redrawn with every frame; pyqtgraph's automatic bins (hundreds for
    16-bit data) make its filled curve the costliest thing painted on the GUI thread.
    """

    def getHistogram(self, bins=HISTOGRAM_BINS, step="auto", perChannel=False,
                     targetImageSize=200, **kwargs):
        return super().getHistogram(bins=bins, step=step, perChannel=perChannel,
                                    targetImageSize=targetImageSize, **kwargs)


def make_view(name: str) -> pg.ImageView:
    """An image view with a histogram and levels, without the ROI/normalisation buttons."""
    # ImageView insists on an item that already holds an image: a 1x1 placeholder.
    view = pg.ImageView(name=name, imageItem=_ImageItem(np.zeros((1, 1), np.float32)))
    view.ui.roiBtn.hide()
    view.ui.menuBtn.hide()
    view.setObjectName(name)
    view.imageItem.hide()  # until a real image arrives
    view.has_image = False
    return view


def show(view: pg.ImageView, image: np.ndarray, *, keep_levels: bool = True) -> None:
    """Draw ``image`` (rows, cols); the first image sets the levels, later ones keep the
    operator's (unless ``keep_levels`` is False)."""
    image = np.asarray(image)
    first = not view.has_image
    if image.dtype.kind == "f":
        image = np.nan_to_num(image, nan=0.0, posinf=0.0, neginf=0.0)
    if first:
        view.imageItem.show()  # before the first fit, which skips hidden items
    saved = getattr(view, "saved_levels", None)
    if first and saved is not None:  # levels restored from the settings win over auto levels
        view.setImage(image, autoLevels=False, levels=saved, autoRange=True,
                      autoHistogramRange=True)
    else:
        view.setImage(image, autoLevels=first or not keep_levels, autoRange=first,
                      autoHistogramRange=first or not keep_levels)
    if first:
        # Fitted once; later frames keep the operator's zoom and skip the bounds pass.
        view.getView().disableAutoRange()
    view.has_image = True


def levels(view: pg.ImageView) -> list[float] | None:
    return [float(v) for v in view.getHistogramWidget().getLevels()] if view.has_image else None


def set_levels(view: pg.ImageView, lo_hi) -> None:
    try:
        lo, hi = (float(v) for v in lo_hi)
    except (TypeError, ValueError):
        return
    if not hi > lo:
        return
    if view.has_image:
        view.setLevels(lo, hi)
    else:
        view.saved_levels = (lo, hi)


def shown_image(view: pg.ImageView) -> np.ndarray | None:
    """The array the view currently draws (what tests compare with the engine)."""
    return np.asarray(view.image) if view.has_image else None

"""Image panes: a titled pyqtgraph image in (row, col) order with compact level controls,
a cursor readout, a scale bar in mm on reference-plane images and a colour bar where a colour
map is used.

No histogram is computed by default (it was the costliest thing drawn per frame, and as wide
as the image): new images get percentile auto levels (``engine.lab.levels``) unless the
levels are locked; "Auto" re-levels the shown image; the "Levels" menu sets them by number,
locks them, and marks pixels at or beyond them (blue below, red above) through the lookup
table, so marking costs nothing per frame.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF, Qt, Signal
from PySide6.QtGui import QFontMetrics
from PySide6.QtWidgets import (QDoubleSpinBox, QFormLayout, QGridLayout, QHBoxLayout, QLabel, QMenu,
                               QSizePolicy, QToolButton, QVBoxLayout, QWidget, QWidgetAction)

from engine.lab.levels import auto_levels
from engine.lab.live import Strided
from engine.lab.measure import readout, scale_bar_mm

pg.setConfigOptions(imageAxisOrder="row-major", antialias=False)

CLIP_LOW_RGB, CLIP_HIGH_RGB = (40, 90, 255), (255, 40, 40)
SCALE_BAR_RGB = (255, 255, 255)
GREY = pg.ColorMap(pos=[0.0, 1.0], color=[(0, 0, 0), (255, 255, 255)])


def grey_lut(*, mark_clipped: bool) -> np.ndarray:
    lut = np.repeat(np.arange(256, dtype=np.uint8)[:, None], 3, axis=1)
    if mark_clipped:
        lut[0], lut[-1] = CLIP_LOW_RGB, CLIP_HIGH_RGB
    return lut


class TitleLabel(QLabel):
    """A pane's title: bold, word-wrapped, at least as wide as its longest word. In a narrow
    pane it takes more lines instead of being cut ("SAP at the foca", "Matt" at 1280x800),
    and only its longest word sets the pane's minimum width."""

    def __init__(self, text: str = ""):
        super().__init__()
        self.setStyleSheet("font-weight: bold")
        self.setWordWrap(True)
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Minimum)
        self.setText(text)

    def setText(self, text: str) -> None:
        super().setText(text)
        self.setToolTip(text)
        bold = self.font()
        bold.setBold(True)
        metrics = QFontMetrics(bold)
        self.setMinimumWidth(max([metrics.horizontalAdvance(w) for w in text.split()] + [30]) + 2)


class ImagePane(QWidget):
    """A titled image view.

    Parameters
    ----------
    name : object name (settings keys, tests).
    title : shown above the image.
    colormap : a pyqtgraph colour map name (e.g. "viridis"); None: grey.
    units : the colour bar's label (e.g. "depth (mm)"); given, the pane has a colour bar
        (grey or ``colormap``).
    invalid : what a NaN pixel means (e.g. "no depth"): NaN is then drawn transparent, over
        the view's black, and the colour bar says "black: <invalid>"; None: NaN drawn as 0.
    hint : what will appear here and what makes it appear, shown over the empty view until
        the first image (a first start was a window of black panes).

    Attributes
    ----------
    image : the array drawn (NaN drawn as 0, or kept where ``invalid`` is given), or None.
    data : the array as given (NaN kept): what the readout and measurements use.
    px_mm : mm per image pixel on the reference plane (readout in mm, scale bar), or None.
    locked : levels kept for new images.
    """

    levels_changed = Signal(float, float)
    image_shown = Signal()

    def __init__(self, name: str, title: str = "", *, colormap: str | None = None,
                 units: str = "", invalid: str | None = None, hint: str = "", parent=None):
        super().__init__(parent)
        self.setObjectName(name)
        self.image: np.ndarray | None = None
        self.data: np.ndarray | None = None
        self.step = 1  # image pixels are every step-th pixel of the original
        self.px_mm: float | None = None
        self.locked = False
        self._levels: tuple[float, float] | None = None
        self._shape = None
        self._scale_bar = None
        self.title = TitleLabel(title)
        self.auto_button = self._tool("Auto", "Auto levels: 0.5th to 99.5th percentile of "
                                      "this image (A with the pointer over it)")
        self.auto_button.clicked.connect(self.auto_levels)
        self.levels_label = QLabel(" ")
        self.levels_label.setToolTip("black and white levels of the display")
        self.levels_button = self._tool("Levels", "Black and white levels by number, lock them "
                                        "for new images, mark clipped pixels")
        self._build_levels_menu()
        header = QHBoxLayout()
        header.setContentsMargins(0, 0, 0, 0)
        header.setSpacing(2)
        header.addWidget(self.title, 1)
        for button in (self.auto_button, self.levels_button):
            header.addWidget(button)
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setToolTip(f"{title}: wheel zooms, drag pans, right click for the view "
                                 "menu; the line below reads the pixel under the pointer")
        self.graphics.ci.setContentsMargins(0, 0, 0, 0)
        self.view_box = self.graphics.addViewBox(lockAspect=True, invertY=True, enableMenu=True)
        self.view_box.setMenuEnabled(True)
        self.imageItem = pg.ImageItem(axisOrder="row-major")
        self.imageItem.hide()
        self.view_box.addItem(self.imageItem)
        self.colormap = pg.colormap.get(colormap) if colormap else None
        self.invalid = invalid
        self.color_bar = None
        if units:
            # Black is not a colour of the map (viridis starts dark purple), so "no value"
            # drawn black cannot be read as a value.
            label = units if invalid is None else f"{units}; black: {invalid}"
            self.color_bar = pg.ColorBarItem(values=(0, 1), colorMap=self.colormap or GREY,
                                             label=label, interactive=False, width=12)
            self.graphics.addItem(self.color_bar)
        self._apply_lut()
        self.readout = QLabel(" ")
        self.readout.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        self.readout.setToolTip("row, col (position in mm on the reference plane): value "
                                "under the pointer")
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.setSpacing(1)
        layout.addLayout(header)
        # The hint lies over the view (one grid cell holds both) and lets the mouse through.
        self.hint = QLabel(hint)
        self.hint.setWordWrap(True)
        self.hint.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.hint.setStyleSheet("color: #9a9a9a; background: transparent; padding: 6px")
        self.hint.setAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents)
        self.hint.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Ignored)
        self.hint.setVisible(bool(hint))
        view = QGridLayout()
        view.addWidget(self.graphics, 0, 0)
        view.addWidget(self.hint, 0, 0)
        layout.addLayout(view, 1)
        footer = QHBoxLayout()
        footer.setContentsMargins(0, 0, 0, 0)
        footer.addWidget(self.readout, 1)
        footer.addWidget(self.levels_label)
        layout.addLayout(footer)
        self.graphics.scene().sigMouseMoved.connect(self._mouse_moved)

    # Construction helpers ----------------------------------------------------------------
    def _tool(self, text: str, tip: str, *, checkable: bool = False) -> QToolButton:
        button = QToolButton(text=text, checkable=checkable, autoRaise=True)
        # As wide as the text (and no menu arrow on "Levels"): Qt's own margins took ~12 px a
        # button, which the titles need in the Matte dock's two panes at 1280x800.
        button.setStyleSheet("QToolButton { padding: 0px 1px; } "
                             "QToolButton::menu-indicator { image: none; width: 0px; }")
        button.setFixedWidth(button.fontMetrics().horizontalAdvance(text) + 8)
        button.setToolTip(tip)
        button.setFocusPolicy(Qt.FocusPolicy.NoFocus)
        return button

    def _build_levels_menu(self) -> None:
        menu = QMenu(self)
        box = QWidget()
        form = QFormLayout(box)
        self.lo_spin = QDoubleSpinBox(decimals=4, minimum=-1e12, maximum=1e12)
        self.hi_spin = QDoubleSpinBox(decimals=4, minimum=-1e12, maximum=1e12)
        self.lo_spin.setToolTip("black level: values at or below draw black")
        self.hi_spin.setToolTip("white level: values at or above draw white")
        form.addRow("black", self.lo_spin)
        form.addRow("white", self.hi_spin)
        for spin in (self.lo_spin, self.hi_spin):
            spin.editingFinished.connect(lambda: self.set_levels(self.lo_spin.value(),
                                                                 self.hi_spin.value()))
        action = QWidgetAction(menu)
        action.setDefaultWidget(box)
        menu.addAction(action)
        self.lock_button = menu.addAction("Lock levels for new images")
        self.lock_button.setCheckable(True)
        self.lock_button.setToolTip("Keep these levels for new images (otherwise each new "
                                    "image gets auto levels)")
        self.lock_button.toggled.connect(self._lock_toggled)
        self.clip_button = menu.addAction("Mark clipped pixels (blue below, red above)")
        self.clip_button.setCheckable(True)
        self.clip_button.setToolTip("Pixels at or beyond the levels: blue below, red above")
        self.clip_button.toggled.connect(lambda *_: self._apply_lut())
        menu.setToolTipsVisible(True)
        self.levels_button.setMenu(menu)
        self.levels_button.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)

    # Drawing -----------------------------------------------------------------------------
    @property
    def has_image(self) -> bool:
        return self.image is not None

    def show_image(self, image) -> None:
        """Draw ``image`` (rows, cols), or an ``engine.lab.live.Strided`` one at its original
        size; auto levels unless locked; fitted when its shape is new."""
        step = 1
        if isinstance(image, Strided):
            image, step = image.image, int(image.step)
        self.step = step
        self.data = levels_from = image = np.asarray(image)
        if image.dtype.kind == "f" and not np.isfinite(image).all():
            # NaN marks invalid pixels, left out of the levels: drawn transparent (pyqtgraph's
            # NaN) where the pane says what they mean, else as 0.
            image = (np.where(np.isinf(image), np.nan, image) if self.invalid is not None
                     else np.nan_to_num(image, nan=0.0, posinf=0.0, neginf=0.0))
        if not self.locked or self._levels is None:
            self._levels = auto_levels(levels_from)
        self.image = image
        self.imageItem.setImage(image, levels=self._levels, autoLevels=False)
        if step != 1 or (self._shape is not None and self._shape[1] != 1):
            self.imageItem.setRect(QRectF(0, 0, image.shape[1] * step, image.shape[0] * step))
        if (image.shape, step) != self._shape:
            self._shape = (image.shape, step)
            self.imageItem.show()
            self.view_box.autoRange(padding=0)
            self._place_scale_bar()
        self.hint.hide()
        self._levels_shown()
        self.image_shown.emit()

    def clear(self) -> None:
        self.image, self.data, self._shape = None, None, None
        self.imageItem.clear()
        self.imageItem.hide()
        self.hint.setVisible(bool(self.hint.text()))

    def shown_image(self) -> np.ndarray | None:
        return None if self.image is None else np.asarray(self.image)

    # Levels ------------------------------------------------------------------------------
    def levels(self) -> list[float] | None:
        return None if self._levels is None else [float(v) for v in self._levels]

    def set_levels(self, lo: float, hi: float, *, lock: bool = True) -> None:
        """The operator's levels (kept for new images: locked, unless ``lock`` is False)."""
        lo, hi = float(lo), float(hi)
        if not hi > lo:
            return
        self._levels = (lo, hi)
        if lock:
            self.lock_button.setChecked(True)
        if self.image is not None:
            self.imageItem.setLevels(self._levels)
        self._levels_shown()

    setLevels = set_levels  # the pyqtgraph ImageView spelling

    def auto_levels(self) -> None:
        """Percentile levels of the shown image, and unlock."""
        self.lock_button.setChecked(False)
        if self.image is not None:
            self._levels = auto_levels(self.image)
            self.imageItem.setLevels(self._levels)
            self._levels_shown()

    def _lock_toggled(self, on: bool) -> None:
        self.locked = bool(on)
        if self._levels is not None:
            self._levels_shown()

    def _levels_shown(self) -> None:
        lo, hi = self._levels
        for spin, value in ((self.lo_spin, lo), (self.hi_spin, hi)):
            spin.blockSignals(True)
            spin.setValue(value)
            spin.blockSignals(False)
        self.levels_label.setText(f"{lo:.4g} – {hi:.4g}" + (" (locked)" if self.locked else ""))
        if self.color_bar is not None:
            self.color_bar.setLevels((lo, hi))
        self.levels_changed.emit(lo, hi)

    def _apply_lut(self) -> None:
        if self.colormap is not None:
            lut = self.colormap.getLookupTable(nPts=256)
            if self.clip_button.isChecked():
                lut = lut.copy()
                lut[0, :3], lut[-1, :3] = CLIP_LOW_RGB, CLIP_HIGH_RGB
        else:
            lut = grey_lut(mark_clipped=self.clip_button.isChecked())
        self.imageItem.setLookupTable(lut)

    # Readout and scale bar ---------------------------------------------------------------
    @property
    def scale_bar(self):
        """The scale bar drawn (a ``pyqtgraph.ScaleBar``; its label is ``.text``), or None."""
        return self._scale_bar

    def set_px_mm(self, px_mm: float | None) -> None:
        """Pixels of this pane are ``px_mm`` on the reference plane (None: not on it)."""
        self.px_mm = None if px_mm is None else float(px_mm)
        self._place_scale_bar()

    def _place_scale_bar(self) -> None:
        if self._scale_bar is not None:
            # Not setParentItem(None): pyqtgraph's ScaleBar re-anchors to its parent there.
            self.graphics.scene().removeItem(self._scale_bar)
            self._scale_bar = None
        if self.px_mm is None or self.image is None:
            return
        length_mm = scale_bar_mm(self.image.shape[1] * self.step, self.px_mm)
        # White on a dark box, the bar outlined in black: readable on any image (pyqtgraph's
        # grey bar and light text vanished on the white tiles of a pattern).
        # The label is centred on the bar: half its width from the view's right edge (the
        # label of a short bar stuck out of small panes, "10 mn").
        label = f"{length_mm:g} mm"
        inset_px = max(12, QFontMetrics(self.font()).horizontalAdvance(label) // 2 + 8)
        bar = pg.ScaleBar(size=length_mm / self.px_mm, suffix="", offset=(-inset_px, -12),
                          brush=SCALE_BAR_RGB, pen=pg.mkPen((0, 0, 0), width=1))
        bar.text.setText(label)
        bar.text.setColor(SCALE_BAR_RGB)
        bar.text.fill = pg.mkBrush(0, 0, 0, 190)
        bar.setParentItem(self.view_box)  # anchors it at the bottom right
        self._scale_bar = bar

    def value_text(self, row: float, col: float) -> str | None:
        return None if self.data is None else readout(self.data, row, col, px_mm=self.px_mm,
                                                      step=self.step)

    def _mouse_moved(self, pos) -> None:
        if self.image is None:
            return
        point = self.view_box.mapSceneToView(pos)
        text = self.value_text(point.y(), point.x())
        self.readout.setText(text or " ")

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_A:
            self.auto_levels()
        else:
            super().keyPressEvent(event)


def make_view(name: str, title: str = "", **kwargs) -> ImagePane:
    return ImagePane(name, title, **kwargs)


def bar_over_views(widget, bar, *views) -> QVBoxLayout:
    """``widget``'s layout: the tool ``bar`` above ``views`` side by side (they take the
    height), no margins; returned so that a pane can add rows below."""
    images = QHBoxLayout()
    for view in views:
        images.addWidget(view)
    layout = QVBoxLayout(widget)
    layout.setContentsMargins(0, 0, 0, 0)
    layout.addLayout(bar)
    layout.addLayout(images, 1)
    return layout


def show(view: ImagePane, image: np.ndarray) -> None:
    view.show_image(image)


def levels(view: ImagePane) -> list[float] | None:
    return view.levels() if view.has_image else None


def set_levels(view: ImagePane, lo_hi) -> None:
    """Levels restored from the settings: locked (the operator had set them)."""
    try:
        lo, hi = (float(v) for v in lo_hi)
    except (TypeError, ValueError):
        return
    view.set_levels(lo, hi)


def shown_image(view: ImagePane) -> np.ndarray | None:
    """The array the view currently draws (what tests compare with the engine)."""
    return view.shown_image()

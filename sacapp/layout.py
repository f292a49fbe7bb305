"""Window layout: docks added by name, the first-start size, and what the layout tests
measure (how much of its pane each image gets, dock tabs overlapping other widgets)."""

from __future__ import annotations

from PySide6.QtCore import QRect, Qt
from PySide6.QtWidgets import QDockWidget, QMainWindow, QTabBar, QTabWidget, QWidget

LEFT = Qt.DockWidgetArea.LeftDockWidgetArea
RIGHT = Qt.DockWidgetArea.RightDockWidgetArea
FIRST_START_SHARE = 0.94  # of the screen's available area
DOCK_SHARE = 0.21  # of the window's width, per dock column


def add_dock(window: QMainWindow, name: str, pages: list[tuple[str, QWidget]], area) -> QDockWidget:
    """Add dock ``name`` (object name ``dock-<name>``, kept by the saved layout) holding
    ``pages`` ``[(title, widget), ...]``: one page is the dock's widget, several are tabs of a
    ``QTabWidget`` in it. ``window.docks[name]`` holds the dock, ``window.pages[title]`` each
    page as ``(dock, tabs or None, widget)``."""
    dock = QDockWidget(name, window)
    dock.setObjectName(f"dock-{name}")
    if len(pages) == 1:
        tabs, (_, content) = None, pages[0]
    else:
        tabs = content = QTabWidget()
        tabs.setObjectName(f"tabs-{name}")
        tabs.setDocumentMode(True)
        for title, widget in pages:
            tabs.addTab(widget, title)
    dock.setWidget(content)
    dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable
                     | QDockWidget.DockWidgetFeature.DockWidgetFloatable
                     | QDockWidget.DockWidgetFeature.DockWidgetClosable)
    window.addDockWidget(area, dock)
    window.docks[name] = dock
    for title, widget in pages:
        window.pages[title] = (dock, tabs, widget)
    return dock


def show_page(window: QMainWindow, title: str) -> None:
    """Show page ``title``: its dock visible and raised, its tab current."""
    dock, tabs, widget = window.pages[title]
    dock.show()
    dock.raise_()
    if tabs is not None:
        tabs.setCurrentWidget(widget)


def first_start_size(window: QMainWindow) -> None:
    """Fill most of the screen the window is on, centred; dock columns at ``DOCK_SHARE``."""
    screen = window.screen() or window.windowHandle() and window.windowHandle().screen()
    if screen is None:
        return
    area = screen.availableGeometry()
    width, height = int(area.width() * FIRST_START_SHARE), int(area.height() * FIRST_START_SHARE)
    window.resize(width, height)
    window.move(area.x() + (area.width() - width) // 2, area.y() + (area.height() - height) // 2)
    size_docks(window, width)


def size_docks(window: QMainWindow, width: int) -> None:
    columns = {}
    for dock in window.docks.values():
        if dock.isVisible() or not dock.isHidden():
            columns.setdefault(window.dockWidgetArea(dock), dock)
    docks = list(columns.values())
    if docks:
        window.resizeDocks(docks, [int(width * DOCK_SHARE)] * len(docks),
                           Qt.Orientation.Horizontal)


# What the layout tests measure --------------------------------------------------------
def global_rect(widget: QWidget) -> QRect:
    return QRect(widget.mapToGlobal(widget.rect().topLeft()), widget.size())


def image_occupancy(pane) -> float:
    """How much of its pane an image pane's image gets: the image's drawn width over the
    width it would have if fitted to the whole pane (aspect kept), so 1.0 means the title,
    level controls and readout take no room from the image.

    pane : a ``sacapp.imaging.ImagePane`` showing an image.
    """
    item, box = pane.imageItem, pane.view_box
    rows, cols = pane.image.shape[:2]
    shown = box.mapViewToDevice(item.mapRectToView(item.boundingRect())).boundingRect()
    # The visible part of the image inside the view (zoomed in counts as the whole view).
    view = box.mapRectToDevice(box.boundingRect())
    visible = shown.intersected(view)
    fitted_width = min(pane.width(), pane.height() * cols / rows)
    return float(visible.width() / fitted_width) if fitted_width > 0 else 0.0


def tab_overlaps(window: QMainWindow) -> list[str]:
    """Tab bars (of dock areas or of tab widgets) drawn over the content of a dock or of the
    central widget they do not belong to: one line per overlap (empty when clean)."""
    problems = []
    bars = [b for b in window.findChildren(QTabBar) if b.isVisible()]
    contents = [window.centralWidget()] + [d.widget() for d in window.docks.values()
                                           if d.isVisible()]
    for bar in bars:
        rect = global_rect(bar)
        for content in contents:
            if content is None or not content.isVisible() or content.isAncestorOf(bar):
                continue
            if rect.intersects(global_rect(content)):
                problems.append(f"tab bar {[bar.tabText(i) for i in range(bar.count())]} "
                                f"over {content.objectName() or type(content).__name__}")
    return problems


def text_cut(label) -> bool:
    """Whether a ``QLabel``'s text needs more room than the label has (word-wrapped labels
    may take several lines; a single word wider than the label is cut either way)."""
    from PySide6.QtCore import QRect
    from PySide6.QtGui import QFontMetrics

    text, width, height = label.text(), label.contentsRect().width(), label.contentsRect().height()
    if not text.strip():
        return False
    metrics = QFontMetrics(label.font())
    if label.wordWrap():
        needed = metrics.boundingRect(QRect(0, 0, width, 100000),
                                      int(Qt.TextFlag.TextWordWrap), text)
    else:
        needed = metrics.boundingRect(text)
        needed.setWidth(metrics.horizontalAdvance(text))
    return needed.width() > width + 1 or needed.height() > height + 1


def cut_titles(window: QMainWindow) -> list[str]:
    """Titles of the visible image panes and plots that are cut: one line each."""
    import pyqtgraph as pg
    from PySide6.QtGui import QFontMetricsF

    from sacapp.imaging import ImagePane

    problems = [f"title {pane.title.text()!r} of {pane.objectName()} cut at "
                f"{pane.title.width()}x{pane.title.height()} px"
                for pane in window.findChildren(ImagePane)
                if pane.isVisible() and text_cut(pane.title)]
    for plot in window.findChildren(pg.PlotWidget):
        title = plot.getPlotItem().titleLabel
        if plot.isVisible() and title.isVisible() and title.text:
            item = title.item
            needed = QFontMetricsF(item.font()).horizontalAdvance(item.toPlainText())
            if needed > plot.getPlotItem().width() + 1:
                problems.append(f"plot title {item.toPlainText()!r} cut: {needed:.0f} px "
                                f"in {plot.getPlotItem().width():.0f}")
    return problems


def tick_label_overlaps(window: QMainWindow) -> list[str]:
    """Tick labels of the visible plots drawn over each other, and axis titles longer than
    their axis: one line each. The label boxes are the text's full height (``QFontMetrics``)
    about the place pyqtgraph draws it."""
    import pyqtgraph as pg
    from PySide6.QtCore import QRectF
    from PySide6.QtGui import QFontMetricsF, QImage, QPainter

    problems = []
    for plot in window.findChildren(pg.PlotWidget):
        if not plot.isVisible():
            continue
        for side, entry in plot.getPlotItem().axes.items():
            axis = entry["item"]
            if not axis.isVisible() or not axis.style["showValues"]:
                continue
            image = QImage(8, 8, QImage.Format.Format_ARGB32)
            painter = QPainter(image)
            if axis.style["tickFont"]:
                painter.setFont(axis.style["tickFont"])
            height = QFontMetricsF(painter.font()).height()
            specs = axis.generateDrawSpecs(painter)
            painter.end()
            boxes = [(QRectF(r.x(), r.center().y() - height / 2, r.width(), height), text)
                     for r, _, text in (specs[2] if specs else [])]
            for i, (a, ta) in enumerate(boxes):
                for b, tb in boxes[i + 1:]:
                    if a.intersected(b).width() > 0 and a.intersected(b).height() > 0:
                        problems.append(f"{plot.objectName() or 'plot'} {side} axis: labels "
                                        f"{ta!r} and {tb!r} overlap")
            if axis.label.isVisible() and axis.labelText:
                length = axis.height() if side in ("left", "right") else axis.width()
                needed = axis.label.boundingRect().width()
                if needed > length + 1:
                    problems.append(f"{plot.objectName() or 'plot'} {side} axis title "
                                    f"{axis.labelText!r} cut: {needed:.0f} px on {length:.0f}")
    return problems

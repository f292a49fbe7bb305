"""The Sweep tab: a finished focal sweep (``sac sweep``) browsed by depth, beside its depth
map in mm with a colour bar."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QHBoxLayout, QLabel, QPushButton, QSizePolicy, QSlider, QWidget

from sacapp.imaging import bar_over_views, make_view


class SweepTab(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.open_button = QPushButton("Open sweep...")
        self.open_button.setToolTip("A folder written by `sac sweep` (sweep.json, stack.tif, "
                                    "depth-map.tif)")
        self.depth = QSlider(Qt.Orientation.Horizontal, minimum=0, maximum=0)
        self.depth.setToolTip("Cross-section shown: the swept focal plane")
        self.depth_label = QLabel("no sweep open")
        self.depth_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        # Both panes have a colour bar, so their views are the same size and the linked zoom
        # shows the same part of both (with the bar on one side only, the narrower depth map
        # lost about 20 % of its width to the wider cross-section's range).
        self.section = make_view("sweep-section", "Cross-section (confocal / floodlit)",
                                 units="confocal / floodlit",
                                 hint="Open sweep... shows a folder written by sac sweep, "
                                      "one cross-section per depth")
        self.depth_map = make_view("sweep-depth", "Depth map (black: no depth)",
                                   colormap="viridis", units="depth (mm)", invalid="no depth",
                                   hint="the depth of each pixel's peak response")
        bar = QHBoxLayout()
        bar.addWidget(self.open_button)
        bar.addWidget(self.depth, 2)
        bar.addWidget(self.depth_label, 1)
        bar_over_views(self, bar, self.section, self.depth_map)
        self.sweep = None
        self.depth.valueChanged.connect(self._show_section)
        self.section.view_box.setXLink(self.depth_map.view_box)
        self.section.view_box.setYLink(self.depth_map.view_box)

    def show_sweep(self, sweep, *, px_mm: float | None = None) -> None:
        """Show a ``engine.lab.sweep_view.SweepView``."""
        self.sweep = sweep
        for pane in (self.section, self.depth_map):
            pane.set_px_mm(px_mm)
        self.depth_map.show_image(sweep.depth_map_mm)
        self.depth.setMaximum(len(sweep.depths_mm) - 1)
        self._show_section(self.depth.value())

    def _show_section(self, index: int) -> None:
        if self.sweep is None:
            return
        index = min(int(index), len(self.sweep.depths_mm) - 1)
        self.section.show_image(self.sweep.stack[index])
        self.depth_label.setText(f"{self.sweep.depths_mm[index]:g} mm "
                                 f"({index + 1} of {len(self.sweep.depths_mm)})")

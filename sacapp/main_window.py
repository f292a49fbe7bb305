"""The operator's main window: live view, focal plane, trials, results, matte, projector.

The window builds the docks and tabs, gives each page its controller
(``sacapp.controllers``: the pane, its jobs and the part of ``engine.lab.LabModel`` it
drives), connects the controllers' signals, and runs the 30 Hz tick that lets each of them
take the newest frame, views, products and progress from one-slot queues and draws at most
one large image. It holds no science: every image and number comes from ``engine.lab``.
"""

from __future__ import annotations

import sys

from PySide6.QtCore import QSettings, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCursor, QKeySequence
from PySide6.QtWidgets import (QApplication, QLabel, QMainWindow, QSizePolicy,
                               QTabWidget)

from engine.lab.model import LabModel
from sacapp.controllers.acquisition import AcquisitionControl
from sacapp.controllers.bench import BenchControl
from sacapp.controllers.draw import DrawQueue
from sacapp.controllers.live_confocal import LiveConfocalControl
from sacapp.controllers.live_mode import LiveModeControl
from sacapp.controllers.matte import MatteControl
from sacapp.controllers.patterns import PatternControl
from sacapp.controllers.projector import ProjectorControl
from sacapp.controllers.results import ResultsControl
from sacapp.controllers.sessions import SessionControl
from sacapp.controllers.sweep import SweepControl
from sacapp.help import add_help_menu
from sacapp.imaging import ImagePane
from sacapp.layout import LEFT, RIGHT, add_dock, first_start_size, size_docks
from sacapp.panes.acquire import AcquirePanel
from sacapp.panes.bench import BenchPanel
from sacapp.panes.live import LiveTab
from sacapp.panes.live_confocal import LiveConfocalTab
from sacapp.panes.live_mode import LiveModePanel
from sacapp.panes.matte import MattePanel
from sacapp.panes.patterns import PatternPanel
from sacapp.panes.projector import ProjectorPanel
from sacapp.panes.results import ResultsTab
from sacapp.panes.sessions import SessionPanel
from sacapp.panes.sweep import SweepTab
from sacapp.tasks import Tasks, error_text

# A display's 60 Hz: a 30 Hz tick caps the live confocal video at 30.3 images/s, so one late
# tick put it under issue 25's >= 30; each tick still draws at most one large image.
REFRESH_HZ = 60.0
SHORTCUTS = {"start": ("F5", "start an acquisition"), "stop": ("Esc", "stop the acquisition"),
             "snap": ("F6", "snap a camera frame"),
             "auto": ("A", "auto levels of the image under the pointer")}


class MainWindow(QMainWindow):
    """The lab application window.

    Parameters
    ----------
    settings : where layout and choices persist (default: the user's ``sac/sacapp``).
    bench : a ready ``SimulatedBench`` (tests, benchmarks); None opens the saved rig/scene on a
        thread.
    session_root : where new sessions go and the browser looks (default: saved, else
        ``~/sac-sessions``).
    fsync : make session writes durable (off only for tests and benchmarks).

    Each dock page and tab has its controller: ``acquire_control`` (Acquisition dock and the
    Live tab's camera and views), ``pattern_control`` and ``bench_control`` (Setup dock),
    ``matte_control`` (Matte dock), ``projector_control``, ``session_control`` and
    ``live_mode_control`` (Output dock), ``results_control`` (Results tab and the Live tab's
    SAP and confocal panes), ``sweep_control`` and ``live_confocal_control``.

    ``idle_changed(bool)`` is emitted by the refresh tick when :meth:`is_idle` changes: what
    tests and scripts wait for, instead of reading the window's private state.
    """

    idle_changed = Signal(bool)

    def __init__(self, *, settings: QSettings | None = None, bench=None, session_root=None,
                 fsync: bool = True, bench_file=None):
        super().__init__()
        # The acquisition's threads (capture, writing, rectification) hold the GIL between
        # their numpy calls; a 1 ms switch interval (not 5) lets the GUI thread back sooner.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))
        self.setWindowTitle("sac lab")
        self.settings = settings or QSettings("sac", "sacapp")
        self.model = LabModel()
        self.tasks = Tasks(self)
        self.images = DrawQueue(busy=lambda: self.model.running)
        self.fsync = fsync
        self.messages: list[tuple[str, str]] = []  # (level, text), newest last
        self._was_idle = False
        self._build()
        self._wire()
        self._default_state = self.saveState()
        self._restore(session_root)
        # precise: a coarse timer fires up to 5 % late, and the live confocal video
        # draws one image a tick (issue 25: >= 30 images/s)
        self.refresh_timer = QTimer(self, interval=round(1000 / REFRESH_HZ),
                                    timerType=Qt.TimerType.PreciseTimer)
        self.refresh_timer.timeout.connect(self.refresh)
        self.refresh_timer.start()
        control = self.bench_control
        if bench is not None:
            control.use_simulated((bench, self.bench_panel.rig.currentText(),
                                   self.bench_panel.scene.currentText()))
        elif bench_file or control.last_bench_file():
            control.open_bench_file(bench_file or control.last_bench_file())
        else:
            control.open_simulated()

    # Layout ------------------------------------------------------------------------------
    def _build(self) -> None:
        self.live_tab, self.results_tab, self.sweep_tab = LiveTab(), ResultsTab(), SweepTab()
        self.live_view, self.views_view = self.live_tab.camera, self.live_tab.views
        self.focus_view = self.live_tab.focus
        self.result_view, self.result_choice = self.results_tab.view, self.results_tab.choice
        self.live_confocal_tab = LiveConfocalTab()
        self.tabs = QTabWidget()
        for tab, title in ((self.live_tab, "Live"), (self.results_tab, "Results"),
                           (self.sweep_tab, "Sweep"), (self.live_confocal_tab, "Live confocal")):
            self.tabs.addTab(tab, title)
        self.tabs.setToolTip("Live: camera and refocusing; Results: the products to measure "
                             "and compare; Sweep: a focal sweep by depth")
        self.tabs.setObjectName("central")
        self.setCentralWidget(self.tabs)
        # Messages in the status bar: one line whose width never follows the text, so a
        # message does not re-lay-out (and so repaint) the image views.
        self.message_label = QLabel()
        self.message_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        # Two lines, always (the height never follows the text either): the session's timing
        # line and the sequencer's errors run to ~220 characters and were cut on one line.
        self.message_label.setWordWrap(True)
        self.message_label.setFixedHeight(2 * self.message_label.fontMetrics().lineSpacing() + 2)
        self.message_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.bench_label = QLabel("no bench")
        self.state_label = QLabel("idle")
        self.statusBar().addWidget(self.message_label, 1)
        for label in (self.bench_label, self.state_label):
            self.statusBar().addPermanentWidget(label)

        self.acquire_panel, self.pattern_panel = AcquirePanel(), PatternPanel()
        self.bench_panel, self.matte_panel = BenchPanel(), MattePanel()
        self.projector_panel, self.session_panel = ProjectorPanel(), SessionPanel()
        self.live_mode_panel = LiveModePanel()
        # Docks are not tabified: Qt leaves stale dock tab bars drawn over the content after
        # a layout change (seen at 1280x800 and after restoreState); pages of one dock are
        # tabs of a QTabWidget inside it instead.
        self.setDockOptions(QMainWindow.DockOption.AnimatedDocks)
        self.docks, self.pages = {}, {}
        add_dock(self, "Acquisition", [("Acquisition", self.acquire_panel)], LEFT)
        add_dock(self, "Setup", [("Patterns", self.pattern_panel), ("Bench", self.bench_panel)],
                 LEFT)
        add_dock(self, "Matte", [("Matte", self.matte_panel)], RIGHT)
        # A page, not a third dock on the right: a third dock left the projector preview
        # 83 px tall at 1600x1000 (tests/gui/test_layout.py).
        add_dock(self, "Output", [("Projector", self.projector_panel),
                                  ("Sessions", self.session_panel),
                                  ("Live mode", self.live_mode_panel)], RIGHT)

    def _wire(self) -> None:
        """Each page's controller, and the signals that connect them."""
        ap = self.acquire_panel
        self.session_control = sessions = SessionControl(self, self.session_panel)
        self.pattern_control = patterns = PatternControl(self, self.pattern_panel,
                                                         focal_plane=ap.focal_plane)
        self.acquire_control = acquire = AcquisitionControl(
            self, ap, camera=self.live_view, views=self.views_view, state=self.state_label,
            session_root=sessions.root, settings=self.pattern_panel.settings)
        self.results_control = results = ResultsControl(
            self, self.results_tab, focus=self.focus_view, confocal=self.live_tab.confocal)
        self.matte_control = matte = MatteControl(self, self.matte_panel,
                                                  show_camera_frame=acquire.show_camera_frame)
        self.sweep_control = SweepControl(
            self, self.sweep_tab, session_root=sessions.root,
            show_tab=lambda: self.tabs.setCurrentWidget(self.sweep_tab))
        self.live_confocal_control = live = LiveConfocalControl(
            self, self.live_confocal_tab, focal_plane=ap.focal_plane, session_root=sessions.root)
        self.live_mode_control = LiveModeControl(self, self.live_mode_panel)
        self.projector_control = ProjectorControl(self, self.projector_panel)
        reference = [self.focus_view, self.result_view, self.results_tab.compare,
                     self.live_tab.confocal, self.matte_panel.preview, self.matte_panel.lit,
                     self.pattern_panel.pattern_view]  # reference-plane images: mm readout
        self.bench_control = bench = BenchControl(self, self.bench_panel, label=self.bench_label,
                                                  reference_panes=reference)

        acquire.focal_plane_changed.connect(live.aim)
        acquire.focal_plane_changed.connect(results.refocus)
        acquire.focal_plane_changed.connect(patterns.update_preview)

        def products_changed(new_floodlit: bool = True) -> None:
            results.products_changed(new_floodlit, ap.focal_plane())
            matte.update()

        acquire.products_changed.connect(products_changed)
        sessions.products_changed.connect(products_changed)
        acquire.session_written.connect(sessions.refresh)
        bench.bench_opened.connect(patterns.bench_opened)
        bench.bench_opened.connect(self.projector_control.refresh_screens)
        bench.bench_opened.connect(acquire.show_verify)
        bench.bench_opened.connect(self.live_mode_control.show_camera_controls)
        self._add_actions()

    def _add_actions(self) -> None:
        acquire = self.acquire_control
        self.actions = {}
        for key, (text, slot) in {"start": ("Start acquisition", acquire.start),
                                  "stop": ("Stop acquisition", acquire.stop),
                                  "snap": ("Snap a camera frame", acquire.snap),
                                  "auto": ("Auto levels (image under the pointer)",
                                           self.auto_levels_here)}.items():
            action = QAction(text, self, shortcut=QKeySequence(SHORTCUTS[key][0]))
            # Anywhere in the window, whichever widget has the focus.
            action.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
            action.setToolTip(f"{text} ({SHORTCUTS[key][0]})")
            action.triggered.connect(lambda *_, s=slot: s())
            self.addAction(action)
            self.actions[key] = action
        self.bench_control.add_menu(self.menuBar())
        menu = self.menuBar().addMenu("&Acquisition")
        for key in ("start", "stop", "snap"):
            menu.addAction(self.actions[key])
        view_menu = self.menuBar().addMenu("&View")
        view_menu.addAction(self.actions["auto"])
        for dock in self.docks.values():
            view_menu.addAction(dock.toggleViewAction())
        reset = QAction("Reset layout", self)
        reset.triggered.connect(self.reset_layout)
        view_menu.addAction(reset)
        add_help_menu(self, SHORTCUTS)

    def image_panes(self) -> list:
        """Every image pane of the window (the layout test measures them)."""
        return [p for p in self.findChildren(ImagePane)]

    def auto_levels_here(self) -> None:
        """Auto levels for the image pane under the pointer (all shown panes if none)."""
        under = QApplication.widgetAt(QCursor.pos())
        while under is not None and not isinstance(under, ImagePane):
            under = under.parentWidget()
        panes = [under] if under is not None else [p for p in self.image_panes()
                                                   if p.isVisible()]
        for pane in panes:
            pane.auto_levels()

    def reset_layout(self) -> None:
        self.restoreState(self._default_state)
        size_docks(self, self.width())

    # Messages ----------------------------------------------------------------------------
    def info(self, text: str) -> None:
        self._say("info", text, "")

    def error(self, text: str) -> None:
        self._say("error", text, "color: #c0392b; font-weight: bold")

    def _say(self, level: str, text: str, style: str) -> None:
        self.messages.append((level, text))
        self.message_label.setStyleSheet(style)
        self.message_label.setText(text)
        self.message_label.setToolTip(text)

    def attempt(self, fn, *args, **kwargs):
        """Run ``fn``; a user error becomes a message in the window (returns None)."""
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # a message, never a traceback
            self.error(error_text(exc))
            return None

    # The 30 Hz tick ----------------------------------------------------------------------
    def is_idle(self) -> bool:
        """Nothing left to come: no worker task running, no pattern edit waiting to be checked,
        no image waiting to be drawn, and no acquisition running or with a last frame, view,
        products or state not shown yet."""
        return (not self.tasks.busy and self.pattern_control.idle and self.images.empty
                and self.acquire_control.idle)

    def refresh(self) -> None:
        """Draw whatever is new; called by the timer on the GUI thread."""
        self.live_confocal_control.refresh()
        self.live_mode_control.refresh()
        self.projector_control.refresh()
        self.acquire_control.queue_frames()
        # One large image (or the convergence plot) per tick: each event-loop turn stays
        # short, and at 30 Hz every view still shows its newest image within a few ticks.
        self.images.draw_one()
        self.acquire_control.refresh()
        idle = self.is_idle()
        if idle != self._was_idle:
            self._was_idle = idle
            self.idle_changed.emit(idle)

    # Settings ----------------------------------------------------------------------------
    def _persistent(self) -> tuple:
        return (self.bench_control, self.pattern_control, self.acquire_control,
                self.results_control, self.projector_control)

    def _restore(self, session_root) -> None:
        """What was kept between runs; the first start (nothing saved) fills most of the
        screen."""
        s = self.settings
        for control in self._persistent():
            control.restore(s)
        self.session_control.restore(s, session_root)
        if s.value("geometry") is None or not self.restoreGeometry(s.value("geometry")):
            first_start_size(self)
        if s.value("window_state") is not None:
            self.restoreState(s.value("window_state"))
        self.session_control.refresh()

    def save_settings(self) -> None:
        s = self.settings
        s.setValue("geometry", self.saveGeometry())
        s.setValue("window_state", self.saveState())
        for control in self._persistent() + (self.session_control,):
            control.save(s)
        s.sync()

    def closeEvent(self, event) -> None:
        self.save_settings()
        self.model.stop_live()
        self.model.stop_live_confocal()
        self.acquire_control.close()
        self.projector_control.close_window()
        self.refresh_timer.stop()
        super().closeEvent(event)

"""The operator's main window: live view, focal plane, trials, results, matte, projector.

The window holds no science: every image and number comes from ``engine.lab`` (the
``LabModel`` and the ``LabAcquisition`` it starts). The GUI thread only draws: acquisitions,
bench loading, relighting and session reprocessing run on worker threads, and a 30 Hz timer
takes the newest frame, views, products and progress from one-slot queues.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from PySide6.QtCore import QSettings, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCursor, QKeySequence
from PySide6.QtWidgets import (QApplication, QLabel, QMainWindow, QSizePolicy,
                               QTabWidget)

from engine.lab.live import GapMeter, strided_camera_view
from engine.lab.model import LabModel
from engine.lab.sessions import new_session_folder
from sacapp import imaging
from sacapp.help import add_help_menu
from sacapp.imaging import ImagePane
from sacapp.layout import LEFT, RIGHT, add_dock, size_docks
from sacapp.panes.acquire import AcquirePanel
from sacapp.panes.bench import BenchPanel
from sacapp.panes.live import LiveTab
from sacapp.controllers.live_confocal import LiveConfocalControl
from sacapp.panes.live_confocal import LiveConfocalTab
from sacapp.panes.matte import MattePanel
from sacapp.panes.patterns import PatternPanel
from sacapp.panes.projector import ProjectorPanel
from sacapp.panes.results import ResultsTab
from sacapp.panes.sessions import SessionPanel
from sacapp.panes.sweep import SweepTab
from sacapp.projector_control import ProjectorControl
from sacapp.tasks import LatestJob, Tasks, error_text
from sacapp.window_bench import BenchMixin
from sacapp.window_results import ResultsMixin
from sacapp.window_settings import SettingsMixin
from sacapp.bench_files import BenchFileMixin
from sacapp.controllers.live_mode import LiveModeControl
from sacapp.panes.live_mode import LiveModePanel

REFRESH_HZ = 30.0
SHORTCUTS = {"start": ("F5", "start an acquisition"), "stop": ("Esc", "stop the acquisition"),
             "snap": ("F6", "snap a camera frame"),
             "auto": ("A", "auto levels of the image under the pointer")}


class MainWindow(BenchFileMixin, BenchMixin, ResultsMixin, SettingsMixin,
                 QMainWindow):
    """The lab application window.

    Parameters
    ----------
    settings : where layout and choices persist (default: the user's ``sac/sacapp``).
    rig : a ready ``SimulatedRig`` (tests, benches); None opens the saved rig/scene on a thread.
    session_root : where new sessions go and the browser looks (default: saved, else
        ``~/sac-sessions``).
    fsync : make session writes durable (off only for tests and benches).

    ``idle_changed(bool)`` is emitted by the refresh tick when :meth:`is_idle` changes: what
    tests and scripts wait for, instead of reading the window's private state.
    """

    idle_changed = Signal(bool)

    def __init__(self, *, settings: QSettings | None = None, rig=None, session_root=None,
                 fsync: bool = True, bench_file=None):
        super().__init__()
        # The acquisition's threads (capture, writing, rectification) hold the GIL between
        # their numpy calls; a 1 ms switch interval (not 5) lets the GUI thread back sooner.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))
        self.setWindowTitle("sac lab")
        self.settings = settings or QSettings("sac", "sacapp")
        self.model = LabModel()
        self.tasks = Tasks(self)
        self.fsync = fsync
        self.messages: list[tuple[str, str]] = []  # (level, text), newest last
        self.stall = GapMeter()
        self._last_state: tuple[object, str] | None = None
        self._refocused = None
        self._lit = None
        self._starting = False
        self._pattern_request = None
        self._pending: dict = {}  # view -> callable giving its newest image (drawn one a tick)
        self._deferring = False
        self._convergence_shown = -1
        self._progress_shown = None
        self._was_idle = False
        self._build()
        self.projector_control = ProjectorControl(self)
        self._default_state = self.saveState()
        self._restore(session_root)
        self.refresh_timer = QTimer(self, interval=round(1000 / REFRESH_HZ))
        self.refresh_timer.timeout.connect(self.refresh)
        self.refresh_timer.start()
        if rig is not None:
            self._bench_ready((rig, self.bench_panel.rig.currentText(),
                               self.bench_panel.scene.currentText()))
        elif bench_file or self.last_bench_file():
            self.open_bench_file(bench_file or self.last_bench_file())
        else:
            self.open_bench()

    # Layout ------------------------------------------------------------------------------
    def _build(self) -> None:
        self.live_tab, self.results_tab, self.sweep_tab = LiveTab(), ResultsTab(), SweepTab()
        self.live_view, self.views_view = self.live_tab.camera, self.live_tab.views
        self.focus_view = self.live_tab.focus
        rt = self.results_tab
        self.result_view, self.compare_view, self.result_choice = rt.view, rt.compare, rt.choice
        self.export_format, self.export_button = rt.export_format, rt.export_button
        self.tabs = QTabWidget()
        self.tabs.addTab(self.live_tab, "Live")
        self.tabs.addTab(self.results_tab, "Results")
        self.tabs.addTab(self.sweep_tab, "Sweep")
        self.live_confocal_tab = LiveConfocalTab()
        self.tabs.addTab(self.live_confocal_tab, "Live confocal")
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

        self.acquire_panel = AcquirePanel()
        self.pattern_panel = PatternPanel()
        self.bench_panel = BenchPanel()
        self.matte_panel = MattePanel()
        self.projector_panel = ProjectorPanel()
        self.session_panel = SessionPanel()
        # Docks are not tabified: Qt leaves stale dock tab bars drawn over the content after
        # a layout change (seen at 1280x800 and after restoreState); pages of one dock are
        # tabs of a QTabWidget inside it instead.
        self.setDockOptions(QMainWindow.DockOption.AnimatedDocks)
        self.docks, self.pages = {}, {}
        add_dock(self, "Acquisition", [("Acquisition", self.acquire_panel)], LEFT)
        add_dock(self, "Setup", [("Patterns", self.pattern_panel), ("Bench", self.bench_panel)],
                 LEFT)
        add_dock(self, "Matte", [("Matte", self.matte_panel)], RIGHT)
        self.live_mode_panel = LiveModePanel()
        # A page, not a third dock on the right: a third dock left the projector preview
        # 83 px tall at 1600x1000 (tests/gui/test_layout.py).
        add_dock(self, "Output", [("Projector", self.projector_panel),
                                  ("Sessions", self.session_panel),
                                  ("Live mode", self.live_mode_panel)], RIGHT)

        self.actions = {}
        for key, (text, slot) in {"start": ("Start acquisition", self.start_acquisition),
                                  "stop": ("Stop acquisition", self.stop_acquisition),
                                  "snap": ("Snap a camera frame", self.snap),
                                  "auto": ("Auto levels (image under the pointer)",
                                           self.auto_levels_here)}.items():
            action = QAction(text, self, shortcut=QKeySequence(SHORTCUTS[key][0]))
            # Anywhere in the window, whichever widget has the focus.
            action.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
            action.setToolTip(f"{text} ({SHORTCUTS[key][0]})")
            action.triggered.connect(lambda *_, s=slot: s())
            self.addAction(action)
            self.actions[key] = action
        self.add_bench_menu()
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
        self._wire()

    def _wire(self) -> None:
        self.live_mode_control = LiveModeControl(self, self.live_mode_panel)
        ap = self.acquire_panel
        ap.start_button.clicked.connect(lambda: self.start_acquisition())
        ap.stop_button.clicked.connect(self.stop_acquisition)
        ap.pause_button.toggled.connect(self.pause_acquisition)
        ap.snap_button.clicked.connect(self.snap)
        ap.reacquire_button.clicked.connect(lambda: self.start_acquisition(ap.focal_plane()))
        ap.focal_plane_changed.connect(self.set_focal_plane)
        self.live_confocal_control = LiveConfocalControl(self, self.live_confocal_tab)
        ap.estimator.currentTextChanged.connect(self._estimator_changed)
        ap.verify.currentTextChanged.connect(lambda mode: self.attempt(self.model.set_verify, mode))
        # Typing in a spin box changes it per keystroke: check once the operator pauses.
        self._pattern_timer = QTimer(self, singleShot=True, interval=150)
        self._pattern_timer.timeout.connect(
            lambda: self.set_pattern_settings(self.pattern_panel.settings()))
        self.pattern_panel.changed.connect(lambda *_: self._pattern_timer.start())
        self.pattern_panel.trial_changed.connect(lambda *_: self.update_pattern_preview())
        bp = self.bench_panel
        bp.open_button.clicked.connect(self.open_bench)
        bp.load_button.clicked.connect(self._choose_calibration)
        bp.truth_button.clicked.connect(self.use_truth)
        bp.wizard_button.clicked.connect(lambda: self.open_wizard())
        self.matte_panel.changed.connect(self.update_matte)
        self.matte_panel.light_button.clicked.connect(self.light_with_matte)
        self.wire_results()
        self.refocus_job = LatestJob(self.tasks, lambda plane: self.model.refocused_sap(plane),
                                     self._refocus_ready, self.error, name="sac-refocus")
        sp = self.session_panel
        sp.browse_button.clicked.connect(self._choose_session_root)
        sp.root.editingFinished.connect(self.refresh_sessions)
        sp.open_button.clicked.connect(self._open_selected_session)

    def is_idle(self) -> bool:
        """Nothing left to come: no worker task running, no pattern edit waiting to be checked,
        no image waiting to be drawn, and no acquisition running or with a last frame, view,
        products or state not shown yet."""
        if self.tasks.busy or self._pattern_timer.isActive() or self._pending:
            return False
        acq = self.model.acquisition
        return acq is None or (acq.finished and not (acq.frames.fresh or acq.views.fresh
                                                     or acq.products.fresh)
                               and self._last_state == (acq, acq.state))

    @property
    def lit(self):
        """The last scene lit through the matte (``engine.lab.model.LitResult``), or None."""
        return self._lit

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
        self.messages.append(("info", text))
        self.message_label.setStyleSheet("")
        self.message_label.setText(text)
        self.message_label.setToolTip(text)

    def error(self, text: str) -> None:
        self.messages.append(("error", text))
        self.message_label.setStyleSheet("color: #c0392b; font-weight: bold")
        self.message_label.setText(text)
        self.message_label.setToolTip(text)

    def attempt(self, fn, *args, **kwargs):
        """Run ``fn``; a user error becomes a message in the window (returns None)."""
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # a message, never a traceback
            self.error(error_text(exc))
            return None

    # Acquisition ---------------------------------------------------------------------------
    def session_root(self) -> Path:
        return Path(self.session_panel.root.text()).expanduser()

    def start_acquisition(self, focal_plane=None) -> bool:
        """Start acquiring the panel's patterns into a new session folder.

        The acquisition is built on a worker (patterns, listener, session folder) and then
        runs on the sequencer's thread; returns whether the request was accepted (refusals
        and build errors appear as messages).
        """
        plane = self.acquire_panel.focal_plane() if focal_plane is None else focal_plane
        if self._starting or self.model.running:
            self.error("an acquisition is already running (stop it first)")
            return False
        if self.live_confocal is not None:
            self.error("live confocal is running on the bench (stop it first)")
            return False
        root = self.session_root()
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.error(f"session folder {str(root)!r} cannot be created: {exc.strerror}")
            return False
        folder = new_session_folder(root, stamp=time.strftime("%Y%m%d-%H%M%S"))
        settings, fsync = self.pattern_panel.settings(), self.fsync
        self._starting = True
        self.tasks.run(lambda: self.model.start_acquisition(folder, focal_plane=plane,
                                                            settings=settings, fsync=fsync),
                       self._started, self._start_failed, name="sac-start")
        return True

    def _started(self, acq) -> None:
        self._starting = False
        self.acquire_panel.pause_button.setChecked(False)
        self.info(f"acquiring {acq.total} steps at {acq.focal_plane.describe()} into "
                  f"{acq.folder.name}")

    def _start_failed(self, text: str) -> None:
        self._starting = False
        self.error(text)

    def stop_acquisition(self) -> None:
        # Never wait for the worker here: it may be waiting for this thread to present a frame.
        if self.model.running:
            self.model.acquisition.cancel()

    def pause_acquisition(self, paused: bool) -> None:
        acq = self.model.acquisition
        if acq is None or not self.model.running:
            return
        acq.pause() if paused else acq.resume()

    def snap(self) -> None:
        self.tasks.run(self.model.snap, lambda c: self._show_live(c.image), self.error,
                       name="sac-snap")

    @property
    def live_confocal(self):
        """The running ``engine.lab.live_confocal.LiveConfocal`` (the model's), or None."""
        return self.model.live_confocal

    def set_focal_plane(self, focal_plane) -> None:
        """The depth slider or a tilt control moved (a ``FocalPlane``): refocus the SAP on a
        worker (0.1-0.2 s; a drag is coalesced into the newest plane) and recompose the
        pattern preview; the confocal image waits for a new run."""
        self.model.focal_plane = focal_plane
        if self.live_confocal is not None:
            self.live_confocal.aim(focal_plane)   # re-aim the live patterns for the next window
        if self.model.can_refocus:
            self.refocus_job.submit(focal_plane)
        self.update_pattern_preview()

    def _refocus_ready(self, refocused) -> None:
        self._refocused = refocused
        self._draw(self.focus_view, refocused.image)
        self._update_results()

    # The 30 Hz refresh -------------------------------------------------------------------------
    def refresh(self) -> None:
        """Draw whatever is new; called by the timer on the GUI thread."""
        self._tick()
        idle = self.is_idle()
        if idle != self._was_idle:
            self._was_idle = idle
            self.idle_changed.emit(idle)

    def _tick(self) -> None:
        acq = self.model.acquisition
        self.live_confocal_control.refresh()
        self.live_mode_control.refresh()
        frame = self.projector_control.take_frame()
        if frame is not None:
            self._pending[self.projector_panel.preview] = lambda f=frame[1][0]: f
        if acq is not None:
            item = acq.frames.take()
            if item is not None:
                self._pending[self.live_view] = lambda f=item[1]: strided_camera_view(f)
            views = acq.views.take()  # already a mosaic (made on the acquisition's thread)
            if views is not None:
                self._pending[self.views_view] = lambda v=views: v
        if self._pending:
            # One large image (or the convergence plot) per tick: each event-loop turn stays
            # short, and at 30 Hz every view still shows its newest image within a few ticks.
            target = next(iter(self._pending))
            self._draw_now(target, self._pending.pop(target)())
        if acq is None:
            return
        had_floodlit = self.model.can_refocus
        if self.model.take_products() is not None:
            self._deferring = True  # new products redraw several views: spread over ticks
            try:
                if not had_floodlit or self._refocused is None:
                    self.set_focal_plane(self.acquire_panel.focal_plane())
                self._update_results()
                self.update_matte()
            finally:
                self._deferring = False
        # The state is read before the progress, so a final state recorded below never goes
        # with a progress text from before it.
        state = (acq, acq.state)
        progress = self.model.progress()
        text = progress.text()
        if text != self._progress_shown:
            # Every Qt call lets the acquisition's threads take the GIL, and taking it back
            # waits up to a switch interval: touch the widgets only when the text changed.
            self._progress_shown = text
            self.acquire_panel.show_progress(progress)
            # Short: the dock's progress line says the rest, the messages need the width.
            self.state_label.setText(f"{progress.state} {progress.done}/{progress.total}")
        points = acq.convergence_points()
        if len(points) != self._convergence_shown:
            self._convergence_shown = len(points)
            self._pending[self.acquire_panel.convergence] = lambda p=points: p
        if state != self._last_state:
            self._last_state = state
            self._state_changed(acq)

    def _state_changed(self, acq) -> None:
        if acq.state == "done":
            from engine.lab.acquisition import session_timing

            self.info(f"{acq.folder.name}: {acq.message}; {self.attempt(session_timing, acq.folder)}")
            self.refresh_sessions()
        elif acq.state in ("paused", "failed", "cancelled") and acq.message:
            (self.info if acq.state == "cancelled" or acq.message == "paused"
             else self.error)(f"{acq.folder.name}: {acq.message}")
            self.refresh_sessions()
        if acq.error:
            self.error(acq.error)

    def queue_image(self, view, image) -> None:
        """Draw ``image`` in ``view`` on a coming tick (one large image a tick)."""
        self._pending[view] = lambda: image

    def _draw(self, view, image) -> None:
        """Draw now (the operator's own action) or on a coming tick (new products, or any
        image while an acquisition runs: one large paint per event-loop turn)."""
        if self._deferring or self.model.running:
            self._pending[view] = lambda: image
        else:
            self._pending.pop(view, None)
            imaging.show(view, image)

    def _draw_now(self, target, image) -> None:
        if target is self.acquire_panel.convergence:
            self.acquire_panel.show_convergence(image)
        else:
            imaging.show(target, image)

    def _show_live(self, frame) -> None:
        imaging.show(self.live_view, strided_camera_view(frame))

    def closeEvent(self, event) -> None:
        from PySide6.QtCore import QCoreApplication
        self.save_settings()
        self.model.stop_live()
        self.model.stop_live_confocal()
        if self.model.running:
            # Let the worker reach its end: it may need this thread to present a last frame.
            self.model.acquisition.cancel()
            deadline = time.monotonic() + 10.0
            while self.model.running and time.monotonic() < deadline:
                QCoreApplication.processEvents()
                time.sleep(0.005)
        self.projector_control.close_window()
        self.refresh_timer.stop()
        super().closeEvent(event)

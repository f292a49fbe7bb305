"""The Projector page's controller: the projector window driven from the GUI, screen picked by name, size checked against the
projector's native size, the fullscreen adapter opened on the GUI thread.

The window then mirrors every frame the acquisition shows (``engine.lab.devices``): the
sequencer's worker calls its ``show``, which hands the frame to this thread and returns once
it is presented, with the presentation time.
"""

from __future__ import annotations

from engine.lab.bench import FullscreenProjector, available_screens
from engine.lab.devices import screen_check
from sacapp.tasks import error_text


class ProjectorControl:
    """Wires ``panel`` (``sacapp.panes.projector.ProjectorPanel``) to a ``FullscreenProjector``
    for ``window`` (its model, messages and draw queue); the preview shows the newest frame."""

    def __init__(self, window, panel):
        self.window = window
        self.panel = panel
        self.preferred_screen = ""
        self.screens: list = []
        self.projector: FullscreenProjector | None = None
        self.panel.refresh_button.clicked.connect(self.refresh_screens)
        self.panel.screen.currentTextChanged.connect(self._describe)
        self.panel.open_button.clicked.connect(lambda: self.open_window())
        self.panel.close_button.clicked.connect(self.close_window)
        self.panel.close_button.setEnabled(False)

    def frame_shape(self):
        model = self.window.model
        return model.projector_format()[0] if model.bench_open else None

    def refresh_screens(self) -> None:
        try:
            self.screens = available_screens()
        except Exception as exc:
            self.window.error(f"cannot list the screens: {error_text(exc)}")
            self.screens = []
        names = [name for name, _, _ in self.screens]
        combo = self.panel.screen
        combo.blockSignals(True)
        combo.clear()
        combo.addItems(names)
        if self.preferred_screen in names:
            combo.setCurrentText(self.preferred_screen)
        elif len(names) > 1:
            combo.setCurrentIndex(1)  # not the desktop's primary screen
        combo.blockSignals(False)
        self._describe(combo.currentText())

    def _describe(self, name: str) -> None:
        shape = self.frame_shape()
        if shape is None:
            return
        sizes = {n: size for n, size, _ in self.screens}
        problem = screen_check(self.screens, name, shape)
        native = f"projector native size {shape[2]}x{shape[1]}"
        if problem is None:
            text = f"{name}: {sizes[name][0]}x{sizes[name][1]} px matches the {native}"
        else:
            text = f"{problem}"
        self.panel.size_label.setText(text)
        self.panel.open_button.setEnabled(problem is None and self.projector is None)

    def open_window(self, screen_name: str | None = None) -> bool:
        """Open the fullscreen window on ``screen_name`` (default: the chosen one)."""
        window = self.window
        name = self.panel.screen.currentText() if screen_name is None else screen_name
        shape = self.frame_shape()
        if shape is None:
            window.error("the bench is not open yet")
            return False
        if window.model.running:
            window.error("cannot open the projector window while an acquisition is running")
            return False
        if self.projector is not None:
            self.close_window()
        if not self.screens:
            self.refresh_screens()
        problem = screen_check(self.screens, name, shape)
        if problem is not None:
            window.error(f"projector window refused: {problem}")
            return False
        projector = FullscreenProjector(name, frame_shape=shape,
                                        frame_dtype=window.model.projector_format()[1])
        try:
            projector.open()
        except Exception as exc:
            window.error(f"projector window refused: {error_text(exc)}")
            return False
        try:
            window.model.set_mirror(projector)
        except Exception as exc:
            projector.close()
            window.error(f"projector window refused: {error_text(exc)}")
            return False
        self.projector = projector
        self.preferred_screen = name
        self.panel.open_button.setEnabled(False)
        self.panel.close_button.setEnabled(True)
        window.info(f"projector window fullscreen on {name} ({projector.backend_used})")
        return True

    def close_window(self) -> None:
        if self.projector is None:
            return
        if self.window.model.running:
            self.window.error("stop the acquisition before closing the projector window")
            return
        projector, self.projector = self.projector, None
        self.window.model.set_mirror(None)
        try:
            projector.close()
        except Exception as exc:
            self.window.error(f"closing the projector window: {error_text(exc)}")
        self.panel.close_button.setEnabled(False)
        self._describe(self.panel.screen.currentText())

    def refresh(self) -> None:
        """On the window's tick: queue the newest frame any projector port showed."""
        shown = self.window.model.take_shown()
        if shown is not None:
            self.window.images.queue(self.panel.preview, shown[1][0])

    def restore(self, settings) -> None:
        self.preferred_screen = str(settings.value("screen", ""))

    def save(self, settings) -> None:
        settings.setValue("screen", self.preferred_screen)

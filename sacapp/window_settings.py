"""What the main window keeps between runs, in ``QSettings`` (a mixin of ``MainWindow``):
layout and dock state, rig and scene, pattern settings, locked levels, depth, estimator,
session folder, projector screen. The first start (nothing saved) fills most of the screen."""

from __future__ import annotations

import json
from pathlib import Path

from engine.lab.patterns import PatternSettings
from sacapp import imaging
from sacapp.layout import first_start_size


class SettingsMixin:
    # Settings ------------------------------------------------------------------------------
    def _restore(self, session_root) -> None:
        s = self.settings
        for combo, key in ((self.bench_panel.rig, "rig"), (self.bench_panel.scene, "scene")):
            value = s.value(key, "demo" if key == "rig" else "soldier")
            if combo.findText(str(value)) >= 0:
                combo.setCurrentText(str(value))
        try:
            pattern = json.loads(str(s.value("pattern", "{}")))
        except ValueError:
            pattern = {}
        self.pattern_panel.set_settings(PatternSettings.from_dict(pattern))
        for view, key in ((self.live_view, "levels/live"), (self.result_view, "levels/result")):
            try:
                imaging.set_levels(view, json.loads(str(s.value(key, "null"))))
            except ValueError:
                pass
        root = session_root or s.value("session_root", str(Path.home() / "sac-sessions"))
        self.session_panel.root.setText(str(root))
        try:
            self.acquire_panel.depth_spin.setValue(float(s.value("depth_mm", 0.0)))
        except (TypeError, ValueError):
            pass
        self.acquire_panel.estimator.setCurrentText(str(s.value("estimator", "normalized")))
        self.projector_control.preferred_screen = str(s.value("screen", ""))
        if s.value("geometry") is None or not self.restoreGeometry(s.value("geometry")):
            first_start_size(self)  # fills most of the screen
        if s.value("window_state") is not None:
            self.restoreState(s.value("window_state"))
        self.refresh_sessions()

    def save_settings(self) -> None:
        s = self.settings
        s.setValue("geometry", self.saveGeometry())
        s.setValue("window_state", self.saveState())
        s.setValue("rig", self.bench_panel.rig.currentText())
        s.setValue("scene", self.bench_panel.scene.currentText())
        s.setValue("pattern", json.dumps(self.pattern_panel.settings().to_dict()))
        for view, key in ((self.live_view, "levels/live"), (self.result_view, "levels/result")):
            # Only levels the operator locked are kept; the others follow each new image.
            if view.locked and view.levels() is not None:
                s.setValue(key, json.dumps(view.levels()))
            else:
                s.remove(key)
        s.setValue("session_root", str(self.session_root()))
        s.setValue("depth_mm", self.acquire_panel.depth_mm())
        s.setValue("estimator", self.acquire_panel.estimator.currentText())
        s.setValue("screen", self.projector_control.preferred_screen)
        s.sync()


import pytest
from PySide6.QtCore import QSettings

from lab.conftest import demo_sim_bench  # noqa: F401  (the shared bench fixture)


@pytest.fixture
def make_window(qtbot, demo_sim_bench, tmp_path):  # noqa: F811
    """``make_window()`` -> a MainWindow on the shared bench, settings and sessions in tmp."""
    from sacapp.main_window import MainWindow

    def make(**kwargs):
        settings = QSettings(str(tmp_path / "sacapp.ini"), QSettings.Format.IniFormat)
        window = MainWindow(settings=settings, bench=demo_sim_bench, session_root=tmp_path / "sessions",
                            fsync=False, **kwargs)
        qtbot.addWidget(window)
        window.show()
        return window

    return make


def wait_done(qtbot, window, *, timeout_ms=60000):
    """Wait until the window's acquisition has finished and its last products are shown (the
    window's public idle state: started or refused, finished, everything drawn)."""
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=timeout_ms)  # started (or refused)
    qtbot.waitUntil(lambda: window.model.acquisition is not None
                    and window.model.acquisition.finished, timeout=timeout_ms)
    qtbot.waitUntil(window.is_idle, timeout=timeout_ms)
    return window.model.acquisition


def settle(qtbot, window, *, timeout_ms=10000):
    """Wait until pattern edits have been checked and every background task has reported."""
    qtbot.waitUntil(window.is_idle, timeout=timeout_ms)


def acquire_small(qtbot, window, *, trials: int = 4):
    """A short acquisition started from the window; returns it once its products are shown."""
    window.pattern_panel.trials.setValue(trials)
    settle(qtbot, window)
    window.acquire_control.start()
    return wait_done(qtbot, window)

"""The model never imports Qt: ``import engine`` and every engine module stay headless."""

import subprocess
import sys

ENGINE_MODULES_SCRIPT = r"""
import importlib, pkgutil, sys
import engine
for info in pkgutil.walk_packages(engine.__path__, "engine."):
    if info.name == "engine.devices.fullscreen_qt":
        continue  # the Qt side of the one adapter allowed Qt, imported when it is opened
    importlib.import_module(info.name)
qt = sorted(m for m in sys.modules if m.split(".")[0] in {"PySide6", "PyQt5", "PyQt6", "pyqtgraph", "shiboken6"})
print(",".join(qt))
"""


def test_import_engine_imports_no_qt():
    out = subprocess.run([sys.executable, "-c", ENGINE_MODULES_SCRIPT], capture_output=True,
                         text=True, check=True).stdout.strip()
    assert out == "", f"engine imported Qt modules: {out}"


def test_fullscreen_adapter_module_imports_no_qt_until_opened():
    script = ("import importlib.util, sys\n"
              "spec = importlib.util.find_spec('engine.devices.fullscreen')\n"
              "if spec is not None:\n"
              "    importlib.import_module('engine.devices.fullscreen')\n"
              "print(any(m.startswith('PySide6') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"

"""What the GUI's bench dialogs work on: bench files, the devices a machine offers, the screens,
the display check and the shipped resources.

The GUI reaches the engine only through ``engine.lab`` (a contract in pyproject.toml), so the
pieces of ``engine.bench`` and ``engine.devices`` it needs are named here, in one place.
"""

from engine.base.ports import DeviceError
from engine.bench.check import available_devices, check_bench_file
from engine.bench.devices import open_bench_file
from engine.bench.schema import (PROJECTOR_ADAPTERS, BenchSpec, DeviceEntry, Timing, load_bench,
                                 save_bench)
from engine.devices.display import display_problem
from engine.devices.fullscreen import FullscreenProjector, available_screens
from engine.devices.opencv_probe import probe_opencv_cameras
from engine.resources import resource_names

__all__ = ["DeviceError", "available_devices", "check_bench_file", "open_bench_file",
           "PROJECTOR_ADAPTERS", "BenchSpec", "DeviceEntry", "Timing", "load_bench", "save_bench",
           "display_problem", "FullscreenProjector", "available_screens", "probe_opencv_cameras",
           "resource_names"]

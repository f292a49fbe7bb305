"""Moved to ``engine.base.ports`` (the bottom layer, shared with the simulator and the sessions);
kept as an alias for the adapters."""

from engine.base.frames import check_frame  # noqa: F401
from engine.base.ports import (Camera, CapturedFrame, CaptureTimeout, DeviceError,  # noqa: F401
                               Presented, Projector)

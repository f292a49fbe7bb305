"""sac engine: the headless core of synthetic aperture confocal imaging.

Importing this package never imports Qt; only ``engine.devices.fullscreen`` does, and only
when a fullscreen projector is opened.
"""

import os as _os

__version__ = "0.1.0"

# OpenCV's decoders allocate what a file's header claims, up to 2^30 pixels by default; cap
# it at the largest image sac accepts (engine.storage.limits.MAX_IMAGE_PX) so a damaged or
# hostile frame header is refused instead of allocating gigabytes. Read by OpenCV on first use.
_os.environ.setdefault("OPENCV_IO_MAX_IMAGE_PIXELS", "120000000")

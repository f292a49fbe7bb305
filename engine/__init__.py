"""sac engine: the headless core of synthetic aperture confocal imaging.

Importing this package never imports Qt; only ``engine.devices.fullscreen`` does, and only
when a fullscreen projector is opened.
"""

__version__ = "0.1.0"

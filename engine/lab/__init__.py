"""The lab application's state, headless: everything ``sacapp`` shows is computed here.

The GUI only draws what these objects return and forwards the operator's actions; no module
imports Qt, so every number on screen is testable without a display.

- ``engine.lab.patterns``: pattern settings and their quality figures.
- ``engine.lab.live``: newest-frame slot, redraw throttle, view mosaics, display downsampling.
- ``engine.lab.devices``: a projector that also mirrors frames to a window; screen checks.
- ``engine.lab.acquisition``: one acquisition through the sequencer, with live products.
- ``engine.lab.model``: the bench, calibration, refocusing, mattes, relighting, sessions.
- ``engine.lab.export``: results written as TIFF or PNG.
"""

"""Device ports (``Camera``, ``Projector``) and their adapters.

``null_projector``, ``fullscreen`` (Qt, imported only when opened), ``opencv_camera``,
``folder_camera`` with ``raw_linear``, ``spec`` (adapters from command-line specs), and the
simulated bench's ``simulated``. See ``docs/devices.md``.
"""

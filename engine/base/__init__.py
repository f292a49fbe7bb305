"""The bottom layer: types every other layer shares and none owns.

``plan`` (``Plan``, ``Step``, the focal plane), ``frames`` (``FrameFormat``, ``check_frame``),
``ports`` (the ``Projector`` and ``Camera`` protocols, ``CapturedFrame``, ``Presented``,
``DeviceError``). Imports nothing of the engine but ``engine.errors``; see
``docs/architecture.md`` for the layers above.
"""

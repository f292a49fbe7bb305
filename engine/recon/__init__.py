"""Reconstruction: rectification, streaming confocal estimators, SAP, separation, mattes.

Modules: ``rectify`` (frames -> reference views, refocus shifts), ``stream`` (rectify and
accumulate in one pass), ``accumulator`` (the estimators of
``../shared/design/confocal-math.md``), ``sap`` (mean/median/trimmed combining), ``separation``
(direct/global), ``matte``, ``depth_of_field`` (predicted depth response and band),
``estimate`` (result type, display clamping), ``handmade`` (stated calibrations for tests and
benchmarks). See ``docs/estimators.md``.
"""

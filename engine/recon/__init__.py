"""Reconstruction: rectification, streaming confocal estimators, SAP, separation, mattes.

Modules: ``rectify`` (frames -> reference views, refocus shifts), ``stream`` (rectify and
accumulate in one pass), ``accumulator`` (the running sums behind the estimators of
``../shared/design/confocal-math.md``), ``estimators`` (their formulas), ``coaxial_probes`` and
``coaxial_blur`` (a coaxial camera's own share and its blur), ``sap`` (mean/median/trimmed
combining), ``separation`` (direct/global), ``matte``, ``depth_of_field`` (predicted depth
response and band), ``estimate`` (result type, display clamping), ``handmade`` (stated
calibrations for tests and benchmarks). See ``docs/estimators.md``.
"""

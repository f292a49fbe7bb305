"""Reconstruction: rectification, streaming confocal estimators, SAP, separation, mattes.

Modules: ``rectify`` (frames -> reference views, refocus shifts), ``accumulator`` (the
estimators of ``../shared/design/confocal-math.md``), ``sap`` (mean/median/trimmed combining),
``separation`` (direct/global), ``matte``, ``estimate`` (result type, display clamping),
``handmade`` (stated calibrations for tests and benches).
"""

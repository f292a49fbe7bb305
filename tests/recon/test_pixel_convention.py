"""One pixel convention (docs/conventions.md): every pose format converted once, at its reader.

Real AOS F0 views with an off-centre principal point, written as each format; sac's SAP image
must equal an independent warp written from that format's own documentation
(``bench/bench_pixel_convention.py`` holds the writers and the documented warps and prints
the table for all five formats).
"""

import pytest

FORMATS = ("colmap-text", "colmap-binary", "transforms", "transforms-angle", "aos")


@pytest.mark.parametrize("fmt", FORMATS)
def test_sap_image_equals_the_warp_the_format_documents(shared_data, tmp_path, bench_module, fmt):
    bench = bench_module("bench_pixel_convention")
    bench.DATA = shared_data / "aos-f0-forest"
    views, images = bench.forest_views(3)
    figures = bench.measure(fmt, tmp_path, views, images)
    # the homographies sample where the documented model does, to rounding (measured 1.4e-12)
    assert figures["position_px"] <= 1e-6
    # the bound on the SAP image (measured below 1e-4 px: both warps quantise the
    # sample positions to OpenCV's 1/32 px in the same way)
    assert max(figures["offset_px"]) <= 0.01
    # and the measurement sees the half pixel the old reading (principal point taken as an
    # array coordinate) made: 0.77-0.81 px measured on these views
    assert min(figures["old_offset_px"]) >= 0.5

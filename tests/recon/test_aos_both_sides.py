"""AOS poses take --plane-distance (issue 20.2): the F0 forest flight moved so that its
cameras lie on both sides of z = 0 refocuses exactly (``bench/bench_aos_both_sides.py``)."""


def test_forest_with_cameras_on_both_sides_of_z0_refocuses(shared_data, tmp_path, bench_module):
    bench = bench_module("bench_aos_both_sides")
    bench.DATA = shared_data / "aos-f0-forest"
    convention = bench_module("bench_pixel_convention")
    f = bench.run(tmp_path, convention, count=10)  # the descent: 58..26 m above the ground
    low, high = f["z_range_m"]
    assert low < -10 and high > 10  # the moved centres straddle z = 0 by metres
    # the AOS default plane z = 0 cuts the flight: one line naming the way out, nothing written
    assert f["refused_rc"] == 2 and len(f["refused"].splitlines()) == 1
    assert "--plane-distance" in f["refused"] and not f["refused_out"]
    # with the option: the documented AOS warp to the 0.01 px (measured 1e-5 px)
    assert max(f["offset_px"]) <= 0.01
    assert min(f["finite"]) > 0.5
    # and the same image as the unmoved flight (a translation of the world changes nothing;
    # OpenCV's 1/32 px position quantisation may flip a sample: mean measured 2e-5 grey levels)
    assert f["vs_unmoved_mean"] <= 1e-3

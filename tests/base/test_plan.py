import json

import pytest

from engine.base.plan import Plan
from engine.geometry.plane_induced import FocalPlane
from engine.errors import SacError


def test_order_kinds_and_ids():
    plan = Plan(5, {"kind": "sinuous", "tile_px": 16}, dark=True, floodlit=True, coaxial=True,
                id_bits=2)
    steps = list(plan.steps())
    assert len(plan) == len(steps) == 8
    assert [s.kind for s in steps] == ["dark", "floodlit", "coaxial"] + ["trial"] * 5
    assert [s.trial for s in steps] == [None] * 3 + [0, 1, 2, 3, 4]
    assert [s.frame_id for s in steps] == [0, 1, 2, 3, 0, 1, 2, 3]  # modulo 2 ** id_bits
    assert [s.index for s in steps] == list(range(8))
    assert steps[4].name == "000004_trial_0001" and steps[1].name == "000001_floodlit"
    assert [s.index for s in plan.steps(6)] == [6, 7]
    assert plan.summary() == {"steps": 8, "counts": {"dark": 1, "floodlit": 1, "coaxial": 1,
                                                       "trial": 5}}


def test_round_trip_through_json():
    plan = Plan(32, {"kind": "sinuous"}, dark=True, focal_plane=FocalPlane(12.5, 2.0))
    again = Plan.from_dict(json.loads(json.dumps(plan.to_dict())))
    assert again == plan
    assert [s for s in again.steps()] == [s for s in plan.steps()]


@pytest.mark.parametrize("data,message", [
    ({"schema": "sac-plan", "trials": 3, "surprise": 1}, "unknown field"),
    ({"schema": "other", "trials": 3}, "schema"),
    ({"schema": "sac-plan"}, "missing field 'trials'"),
    ({"schema": "sac-plan", "trials": 3, "steps": 9}, "says 9 steps"),
    # a tilt of 90 degrees or more (FocalPlane's bound is 80) names the field
    ({"schema": "sac-plan", "trials": 3, "focal_plane": {"tilt_rows_deg": 90}},
     r"plan: focal_plane: tilt_rows_deg=90: .* within \+-80"),
    ({"schema": "sac-plan", "trials": 3, "focal_plane": {"depth_mm": "deep"}},
     "plan: focal_plane"),
    ({"schema": "sac-plan", "trials": 3, "pattern": {"tilt_deg": [0, 95]}}, "tilt_cols_deg=95"),
])
def test_bad_plan_documents(data, message):
    with pytest.raises(SacError, match=message):
        Plan.from_dict(data)


def test_bad_parameters():
    with pytest.raises(SacError, match="trials"):
        Plan(-1)
    with pytest.raises(SacError, match="no steps"):
        Plan(0, floodlit=False)
    with pytest.raises(SacError, match="JSON-ready"):
        Plan(3, {"f": object()})
    with pytest.raises(SacError, match="outside"):
        Plan(3).step(4)


def test_one_coaxial_probe_per_virtual_projector_is_named_and_round_trips():
    plan = Plan(2, {"kind": "sinuous"}, floodlit=True, coaxial=(0, 3, 5))
    steps = list(plan.steps())
    assert [(s.kind, s.projector) for s in steps] == [("floodlit", None), ("coaxial", 0),
                                                      ("coaxial", 3), ("coaxial", 5),
                                                      ("trial", None), ("trial", None)]
    assert steps[2].name == "000002_coaxial_proj03" and steps[2].to_dict()["projector"] == 3
    assert plan.head_count == 4 and plan.summary()["counts"]["coaxial"] == 3
    again = Plan.from_dict(json.loads(json.dumps(plan.to_dict())))
    assert again == plan and list(again.steps()) == steps
    for bad in ((), (1, 1), (-1,), ("a",), (True,)):
        with pytest.raises(SacError, match="coaxial"):
            Plan(2, coaxial=bad)
    with pytest.raises(SacError, match="coaxial"):
        Plan.from_dict({"schema": "sac-plan", "trials": 2, "coaxial": "all"})


def test_pattern_probes_follow_each_projectors_probe_with_coaxial_blur():
    plan = Plan(1, {"kind": "sinuous"}, coaxial=(2, 7), coaxial_blur=True)
    assert [(s.kind, s.projector) for s in plan.steps()] == [
        ("floodlit", None), ("coaxial", 2), ("coaxial_pattern", 2), ("coaxial", 7),
        ("coaxial_pattern", 7), ("trial", None)]
    assert plan.step(2).name == "000002_coaxial_pattern_proj02"
    assert Plan.from_dict(json.loads(json.dumps(plan.to_dict()))) == plan
    with pytest.raises(SacError, match="coaxial_blur"):
        Plan(1, coaxial=True, coaxial_blur=True)

"""``sac acquire --coaxial all``: one probe per virtual projector, named in the journal, and
every coaxial camera's reconstruction uses the share its own projector's probe measured."""

import json

import numpy as np

from engine.cli.main import main
from engine.demo.acquire import single_projector_frame, views_under
from engine.devices.simulated import SimulatedRig
from engine.pipeline.replay import replay_session


def test_every_coaxial_camera_gets_the_share_of_its_own_projector(tmp_path):
    session = tmp_path / "session"
    assert main(["acquire", "--rig", "demo", "--scene", "blocks", "--pattern", "pseudo-random",
                 "--trials", "2", "--tile-px", "8", "--coaxial", "all", "--seed", "1",
                 "--out", str(session), "--quiet"]) == 0
    entries = [json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()]
    probes = [e for e in entries if e["kind"] == "coaxial"]
    assert [e["projector"] for e in probes] == list(range(16))
    assert all(f"_coaxial_proj{e['projector']:02d}" in e["files"][0] for e in probes)

    listener = replay_session(session)
    acc = listener.accumulator
    share, valid = acc.coaxial_share()
    rig = SimulatedRig("demo", "blocks", seed=1)
    calib = rig.calibration_truth()
    F = acc.floodlit().image
    for k in (0, 6, 9, 15):   # corners and centre (16 more renders cost 3 s)
        cam = calib.cameras[k]
        # the scene lit by camera k's own projector alone, over the floodlit scene
        own = views_under(rig, calib, single_projector_frame(calib, cam.coaxial_with))[k]
        bright = valid[k] & (F[k] > 0.3 * np.percentile(F[k][valid[k]], 99))
        ratio = own[bright] / F[k][bright]
        # shot noise of two frames; another projector's share differs by its shadows
        assert np.median(np.abs(share[k][bright] - ratio)) < 0.1 * np.median(ratio), k
        assert abs(np.median(share[k][bright]) - 1 / 16) > 0.004, k   # not the nominal 1/M

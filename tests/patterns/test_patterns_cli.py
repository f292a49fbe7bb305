"""``sac patterns`` prints the metrics of the sequence it describes and writes its preview."""

import json

import cv2
import numpy as np

from engine.cli.main import main
from engine.cli.patterns_cmd import PREVIEW_LEVELS, SEPARATOR_PX
from engine.patterns import generate


def test_patterns_command_prints_metrics_and_writes_the_strip(tmp_path, capsys):
    out = tmp_path / "strip.png"
    args = ["patterns", "--family", "permuted", "--trials", "16", "--tile-px", "8",
            "--margin-px", "1", "--fill", "0.5", "--seed", "3", "--shape", "64x96",
            "--grid-offsets", "fixed", "--out", str(out), "--json"]
    assert main(args) == 0
    text = capsys.readouterr().out
    summary = json.loads(text[:text.rindex("}") + 1])
    # 8 x 12 = 96 tiles, each lit in exactly 8 of 16 trials; extraction area 6x6 of 8x8.
    assert summary["tiles"] == 96 and summary["tile_count_min"] == summary["tile_count_max"] == 8
    assert summary["duty_factor"] == 0.5 * 36 / 64
    strip = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert strip.shape == (64, 8 * (96 + SEPARATOR_PX) - SEPARATOR_PX)
    seq = generate("permuted", shape_rc=(64, 96), tile_px=8, margin_px=1, trials=16, seed=3,
                   grid_offsets="fixed")
    lit, extract = seq.trial(2)
    panel = strip[:, 2 * (96 + SEPARATOR_PX):2 * (96 + SEPARATOR_PX) + 96]
    assert np.array_equal(panel == PREVIEW_LEVELS[2], extract)
    assert np.array_equal(panel >= PREVIEW_LEVELS[1], lit)


def test_patterns_command_bad_input_is_one_line_and_exit_2(capsys):
    for args in (["--family", "permuted", "--trials", "15"], ["--family", "sinuous", "--fill", "1.2"],
                 ["--family", "scan", "--tile-px", "8", "--margin-px", "4"],
                 ["--family", "flood", "--shape", "12by12"]):
        assert main(["patterns", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("sac: error:") and "\n" not in err and "Traceback" not in err

"""What ``sac sweep`` says (issue 23.10): the bytes it will write, before it starts, and one
progress line whose count (and so its ETA) covers the reconstruction as well as the capture."""

import re

from engine.sweep.sizes import folder_bytes


def test_the_sweep_says_its_size_first_and_its_eta_covers_the_reconstruction(small_sweep_run):
    out, said = small_sweep_run
    lines = said.strip().splitlines()
    first = re.match(r"sweep: will write about ([\d.]+) MiB into .* \(3 depths x 5 frames of "
                     r"2.5 MiB", lines[0])
    assert first, lines[0]
    planned_mib = float(first.group(1))
    assert folder_bytes(out) / 2**20 <= planned_mib <= 1.10 * folder_bytes(out) / 2**20
    progress = [re.match(r"sweep: (\d+)/(\d+) frames", line) for line in lines[1:]]
    progress = [(int(m.group(1)), int(m.group(2))) for m in progress if m]
    # 3 depths x 5 steps captured, then the same 15 frames read back: 30 in one count
    assert progress and all(total == 30 for _, total in progress)
    assert progress[-1] == (30, 30)
    assert any("reconstruct" in line for line in lines)

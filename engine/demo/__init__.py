"""``sac demo``: the whole loop on the simulated bench, with figures measured against the
simulator's ground truth."""

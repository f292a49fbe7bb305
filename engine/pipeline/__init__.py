"""The confocal loop shared by every path: frames to show for each plan step, and one
listener that turns captured frames into estimates. ``sac demo`` (in memory), ``sac acquire``
(through the sequencer and disk) and ``sac reconstruct`` (from a session) all use them, so
they give the same images."""

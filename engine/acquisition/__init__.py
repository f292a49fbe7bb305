"""Acquisition: plans of steps, the frame-id code and the sequencer that drives the ports."""

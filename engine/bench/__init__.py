"""Bench files (``schema``), the devices they describe (``devices``) and ``sac bench check``'s
measurements (``check``). See docs/bench.md."""

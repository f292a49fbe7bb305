"""Live confocal imaging: camera-space sums, sliding windows, cyclic schedules, DLP bit-planes."""

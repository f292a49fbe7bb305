"""The focal sweep (``sac sweep``): confocal cross-sections at a series of depths, each
acquired as its own session with the patterns refocused (plane + parallax), stacked into a
multi-page TIFF, reduced to a depth map of peak confocal response with a confidence, and the
band width measured against the rig's predicted depth of field. See ``docs/sweep.md``."""

"""The simulated bench: a physically grounded renderer of projectors, mirrors, cameras,
occluders and murky water. Its only input is a physical projector frame; its only output is a
physical camera frame. Ground truth is exposed separately (``engine.sim.truth``)."""

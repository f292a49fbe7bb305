import pytest

from lab.bench import demo_sim_bench as _demo_sim_bench


@pytest.fixture(scope="session")
def demo_sim_bench():
    """The simulated demo bench (a SimulatedBench: the demo rig, the soldier scene, its ports),
    built once for the lab, GUI and device tests."""
    return _demo_sim_bench()

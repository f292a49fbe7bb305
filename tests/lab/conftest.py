import pytest

from lab.bench import demo_sim_bench as _demo_sim_rig


@pytest.fixture(scope="session")
def demo_sim_bench():
    """The simulated demo rig (a SimulatedBench: the soldier scene, its projector and camera),
    built once for the lab, GUI and device tests."""
    return _demo_sim_rig()

import pytest

from engine.lab.model import open_bench


@pytest.fixture(scope="session")
def demo_rig():
    """The demo rig with the soldier scene, built once (seconds) for lab and GUI tests."""
    return open_bench("demo", "soldier")

import pytest

from lab.bench import demo_rig as _demo_rig


@pytest.fixture(scope="session")
def demo_rig():
    """The demo rig with the soldier scene (built once for lab and GUI tests)."""
    return _demo_rig()

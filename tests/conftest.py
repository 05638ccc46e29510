import pytest

from uuv_marl.scenario import load_scenario


@pytest.fixture
def paper_scenario():
    """The paper's Section 5 scenario (envs/paper_v0.toml)."""
    return load_scenario("paper_v0")

import pytest

from omniform.config import load_scenario, scenario_from_dict


@pytest.fixture
def thesis():
    return load_scenario("thesis-numerical")


def make(d):
    return scenario_from_dict(d)


SQUARE = {
    "robots": {"start": [[0, 0], [0, 1], [1, 0], [1, 1]]},
    "formation": {"positions": [[0, 0], [0, 1], [1, 0], [1, 1]], "edges": [[0, 1], [0, 2], [1, 3], [2, 3]]},
    "goal": {"position": [0.5, 0.5]},
}

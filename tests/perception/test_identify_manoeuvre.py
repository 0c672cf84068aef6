"""The identification manoeuvre (control.params.identify_gain, control.reactive.step): with no
graph neighbour identified every robot of a scattered square follows the same group term, so all
teammates move alike and the lidar cannot tell them apart; drifting along its own formation ray
each robot moves differently and is identified."""

from __future__ import annotations

import math

import pytest

from omniform.config import scenario_from_dict
from omniform.control.params import IDENT_GAIN, build_params
from omniform.simulation.engine import run_batch

SQUARE = [[0.0, 0.0], [0.0, 1.5], [-1.5, 0.0], [-1.5, 1.5]]


def _square(**sets: object) -> object:
    start = [[x + 0.75, y - 0.75] for x, y in SQUARE]
    d = {
        "name": "scattered-square",
        "robots": {"start": start, "radius": 0.15, "start_noise_sd": 0.5},
        "formation": {"positions": start, "edges": [[0, 1], [0, 2], [1, 3], [2, 3]]},
        "goal": {"position": [16.0, 0.0]},
        "sensing": {"mode": "lidar", "perception": dict(sets)},
        "sim": {"t_max": 30.0},
    }
    return scenario_from_dict(d)


def test_gain_by_hand() -> None:
    # the square's corners lie 0.75·√2 m from its centre: 0.1 m/s over that radius
    assert build_params(_square())[IDENT_GAIN] == pytest.approx(0.1 / (0.75 * math.sqrt(2)))
    assert build_params(_square(identify_speed=0))[IDENT_GAIN] == 0.0
    ideal = _square().model_copy(update={"sensing": _square().sensing.model_copy(update={"mode": "ideal"})})
    assert build_params(ideal)[IDENT_GAIN] == 0.0


def test_scattered_teammates_are_identified_with_the_manoeuvre() -> None:
    def never(s: object) -> int:
        out = run_batch(s, episodes=12, seed=1_000_000, log_episodes=())
        return sum(r.extras["missed_neighbours"] == r.extras["neighbour_samples"] for r in out.results)

    # measured: 4 of 12 without (4 end `formation`, one more `timeout`), 0 of 12 with it (12/12 succeed)
    assert never(_square(identify_speed=0)) >= 2
    assert never(_square()) == 0

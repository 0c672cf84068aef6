"""The ``comms`` section: defaults that change nothing, and clear errors naming the key."""

from __future__ import annotations

import pytest

from omniform.config import ScenarioError, load_scenario


def test_absent_or_zero_comms_is_off() -> None:
    assert not load_scenario("hexagon-field").comms.enabled
    s = load_scenario("hexagon-field", ["comms.loss=0", "comms.delay=0", "comms.jitter=0"])
    assert not s.comms.enabled
    assert s.comms.age_limit == 0.5


@pytest.mark.parametrize(
    ("over", "where", "text"),
    [
        (["comms.loss=1.0"], "comms.loss", "must be < 1"),
        (["comms.loss=-0.1"], "comms.loss", "must be >= 0"),
        (["comms.loss=0.5", "comms.burst=0.5"], "comms.burst", "must be >= 1"),
        (["comms.loss=0.8", "comms.burst=2"], "comms.burst", "burst >= loss/(1 - loss) = 4"),
        (["comms.delay=0.4", "comms.jitter=0.2"], "comms.max_age", "not more than delay + jitter = 0.6"),
        (["comms.failures=[{robot: 6, at: 3}]"], "comms.failures[0].robot", "there are 6 robots"),
        (["comms.failures=[{robot: 1, at: 3}, {robot: 1, at: 5}]"], "comms.failures[1].robot", "already"),
        (["comms.failures=[{robot: 1, at: -3}]"], "comms.failures[0].at", "must be >= 0"),
        (["comms.failures=[{robot: 1}]"], "comms.failures[0].at", "required"),
        (["comms.los=0.1"], "comms.los", "loss"),
    ],
)
def test_bad_comms_names_the_key(over: list[str], where: str, text: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario("hexagon-field", over)
    msg = str(err.value)
    assert where in msg and text in msg, msg


def test_failures_need_two_survivors_and_the_reactive_law() -> None:
    with pytest.raises(ScenarioError, match="needs two survivors"):
        three = "comms.failures=[{robot: 0, at: 1}, {robot: 1, at: 1}, {robot: 2, at: 1}]"
        load_scenario("exp2-two-obstacles", [three])
    with pytest.raises(ScenarioError, match="reactive controller, not 'dwa'"):
        load_scenario("exp2-two-obstacles", ["controller.type=dwa", "comms.failures=[{robot: 0, at: 1}]"])

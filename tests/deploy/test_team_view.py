"""What a ROS 2 agent knows of its teammates' deaths (deploy/ros2/team_view.py) and what it does
about them (deploy/ros2/rewire.py), without DDS: the news, the hold, the reduced graph."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.core import AgentCore
from omniform.deploy.ros2.team_view import TeamView

SCAN = np.full(360, 2.0)  # a round wall 2 m away: a usable scan


def _running(robot: int, sets: tuple[str, ...] = ()) -> AgentCore:
    """Robot ``robot`` of wall-gap, started at t = 0.1 with every graph neighbour heard."""
    a = AgentCore(load_scenario("wall-gap", list(sets)), AgentSettings(robot=robot))
    a.on_odom(0.0, 0.0, 0.0, 0.1)
    for j in a.neighbours:
        a.on_neighbour_zeta(j, 0.0, 0.0, 0.1)
    a.on_scan(SCAN, 0.1)
    return a


def _feed(a: AgentCore, t: float, silent: tuple[int, ...] = ()) -> None:
    a.on_odom(0.0, 0.0, 0.0, t)
    for j in a.neighbours:
        if j not in silent:
            a.on_neighbour_zeta(j, 0.0, 0.0, t)
    a.on_scan(SCAN, t)


def test_news_keeps_the_earliest_declaration_and_skips_bad_rows() -> None:
    tv = TeamView(load_scenario("wall-gap"), 3, enabled=True)
    assert tv.merge([[0, 4.2, 1]]) and tv.dead == {0: (4.2, 1)} and tv.hold_until == pytest.approx(5.2)
    assert not tv.merge([[0, 4.5, 2]])  # a later declaration of a known death is no news
    assert tv.merge([0, 4.1, 2]) and tv.dead[0] == (4.1, 2)  # flat rows, an earlier one is
    assert not tv.merge([[7, 1.0, 1], [1, math.nan, 2], [1, 1.0, 0.5], [2, -1.0, 1]])
    assert tv.version == 2 and tv.rows().tolist() == [[0.0, 4.1, 2.0]]
    with pytest.raises(ValueError, match="rows of"):
        tv.merge(np.zeros((2, 2)))
    assert tv.holding(5.0) and not tv.holding(5.1)


def test_graph_follows_the_rewiring_rule_in_the_order_of_the_declarations() -> None:
    s = load_scenario("wall-gap", ["formation.edges=[[0,1],[1,2],[2,3]]"])  # the path 0-1-2-3
    tv = TeamView(s, 0, enabled=True)
    tv.learn(1, 5.0, 0)
    assert tv.graph() == ([(2, 3), (0, 2)], [1.0, 1.0]) and tv.added() == [(0, 2, 1)]
    tv.learn(2, 6.0, 3)  # then 2: 0 and 3 are joined (the chain of 2's surviving former neighbours)
    assert tv.graph() == ([(0, 3)], [1.0])
    assert TeamView(s, 0, enabled=False).learn(1, 5.0, 0) is False  # the DWA does not rewire


def test_a_silent_neighbour_is_declared_dead_and_the_news_reaches_the_far_robot() -> None:
    a1, a3 = _running(1), _running(3)  # wall-gap: 1's neighbours are 0 and 3; 3's are 1 and 2
    for k in range(1, 12):
        t = 0.1 + 0.1 * k
        _feed(a1, t, silent=(0,))  # robot 0 falls silent after 0.1 s
        _feed(a3, t)
    assert a1.team.dead == {0: (pytest.approx(1.2), 1)} and a1.neighbours == [3]
    safe, ws = a1.check(1.2)
    assert not safe and [w.code for w in ws] == ["rewiring"] and "robot 0" in ws[0].message
    a3.on_neighbour_dead(1, a1.dead_rows(), 1.25)  # robot 3 never heard robot 0: it learns from 1
    assert a3.team.dead == {0: (pytest.approx(1.2), 1)} and a3.team.hold_until == pytest.approx(2.2)
    assert [w.code for w in a3.check(1.25)[1]] == ["rewiring"] and a3.halt_level(1.25) == 1
    for k in range(1, 12):
        t = 1.2 + 0.1 * k
        _feed(a1, t)
        _feed(a3, t)
    assert a1.check(2.3) == (True, []) and a3.check(2.3) == (True, [])
    assert a1.agent.c_f > 6.25  # one neighbour left: the gain bound for d_i = 1 (capped at the gain)
    assert a1.status(2.3)["team"] == {
        "dead": {"0": {"t": 1.2, "by": 1}}, "hold_until": 2.2, "rewired_at": 1.2, "added_edges": [],
    }  # fmt: skip


def test_a_robot_declared_dead_stops_for_good_and_a_never_heard_one_is_not_declared() -> None:
    a0 = _running(0)
    a0.on_neighbour_dead(1, [[0, 3.0, 1]], 3.0)
    safe, ws = a0.check(3.0)
    assert not safe and "declared_dead" in [w.code for w in ws]
    _feed(a0, 9.0)
    assert "declared_dead" in [w.code for w in a0.check(9.0)[1]]
    # a neighbour never heard is not up yet: the robot waits for it (neighbour_lost), no death
    a = AgentCore(load_scenario("wall-gap"), AgentSettings(robot=1))
    for k in range(15):
        t = 0.1 * k
        a.on_odom(0.0, 0.0, 0.0, t)
        a.on_neighbour_zeta(3, 0.0, 0.0, t)
        a.on_scan(SCAN, t)
    assert not a.team.dead and [w.code for w in a.check(1.4)[1]] == ["neighbour_lost"]
    a.on_neighbour_dead(3, [[1.0, 2.0]], 1.4)  # not rows of robot, t, by
    assert a.ignored["dead_rows"] == 1 and not a.team.dead

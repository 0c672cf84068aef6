"""Built-in scenarios: they load, are listed, and hold the values the docs promise."""

from __future__ import annotations

import math
from itertools import combinations

import pytest

from omniform.config import list_builtin, load_scenario, scenario_hash, scenario_to_yaml
from omniform.config.loader import builtin_names, parse_yaml, scenario_from_dict

EXPECTED = [
    "crossing",
    "dense",
    "doorway",
    "exp1-square",
    "exp2-two-obstacles",
    "exp3-corridor",
    "exp4-narrow-corridor",
    "grid-100",
    "hexagon-field",
    "maze",
    "moving-crossing",
    "narrow-gate",
    "thesis-numerical",
    "u-trap",
    "wall-gap",
]
NEXUS = [
    "crossing",
    "dense",
    "doorway",
    "exp1-square",
    "exp2-two-obstacles",
    "exp3-corridor",
    "exp4-narrow-corridor",
    "maze",
    "u-trap",
]


def test_list_builtin_sorted_with_descriptions() -> None:
    listed = list_builtin()
    names = [n for n, _ in listed]
    assert names == sorted(names)
    assert set(EXPECTED) <= set(names)
    for _, desc in listed:
        assert desc and "\n" not in desc


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_loads_and_round_trips(name: str) -> None:
    s = load_scenario(name)
    assert s.name == name
    assert s.description
    again = scenario_from_dict(parse_yaml(scenario_to_yaml(s)))
    assert again == s
    assert scenario_hash(again) == scenario_hash(s)


def test_thesis_numerical_values() -> None:
    """The thesis' numerical example as the thesis ran it (issue 18, SPEC §2): goal at the origin
    (eq. 3.5), a 0.7 m/s cap on the velocity vector and no other actuator limit, a fixed 300 s
    horizon without a stall stop, 1 ms steps; the DWA's window gets the Gazebo robots' 1 m/s²."""
    s = load_scenario("thesis-numerical")
    assert s.robots.start == [(5, 10), (5, 12), (2, 10), (2, 12)]
    assert s.robots.radius == 0 and s.robots.start_noise_sd == 0
    assert s.formation.positions == [(0, 0), (0, 3), (-2, 0), (-2, 3)]
    assert s.formation.edge_list() == [(0, 1), (0, 2), (1, 3), (2, 3)]
    assert s.goal.final_goal == (0, 0)
    assert [(o.kind, o.circle.center, o.circle.radius) for o in s.world.obstacles if o.circle] == [
        ("circle", (4, 7), 0.75),
        ("circle", (1, 4), 0.75),
    ]
    assert len(s.world.obstacles) == 2
    g = s.controller.gains
    assert (g.c_f, g.c_p, g.c_i, g.c_d, g.c_alpha, g.c_zeta) == (10, 1, 0.9, 0, 400, 10)
    assert s.controller.safe_distance == 0.5
    assert (s.sim.t_max, s.sim.dt) == (300, 0.001)
    a = s.actuator
    assert (a.max_speed, a.max_accel, a.deadzone, a.min_speed) == (0.7, None, 0, 0)
    assert a.accel_limit == math.inf
    assert s.success.stall_time is None and s.success.stall_limit == math.inf
    assert s.controller.dwa.max_accel == 1.0


def test_hexagon_field_geometry() -> None:
    s = load_scenario("hexagon-field")
    assert s.n_robots == 6 and s.robots.radius == 0.15 and s.sim.t_max == 120
    for p in s.formation.positions:
        assert math.hypot(*p) == pytest.approx(1.5, abs=1e-5)
    assert len(s.formation.edge_list()) == 9
    circles = [o.circle for o in s.world.obstacles if o.circle is not None]
    assert len(circles) == 6
    assert all(0.3 <= c.radius <= 0.6 for c in circles)
    for a, b in combinations(circles, 2):
        assert math.dist(a.center, b.center) - a.radius - b.radius >= 2.5
    assert s.goal.final_goal == pytest.approx((14, 0))


def test_moving_crossing_has_a_moving_circle() -> None:
    s = load_scenario("moving-crossing")
    (obs,) = s.world.obstacles
    assert obs.kind == "circle" and obs.is_moving
    assert obs.motion is not None and obs.motion.velocity == (0, -0.4)
    assert s.goal.final_goal == (12, 0)


def test_wall_gap_is_centred_3m() -> None:
    s = load_scenario("wall-gap")
    ends = sorted(min(o.segment.from_[1], o.segment.to[1], key=abs) for o in s.world.obstacles if o.segment)
    assert ends == [-1.5, 1.5]
    assert all(o.segment.from_[0] == o.segment.to[0] == 6 for o in s.world.obstacles if o.segment)


@pytest.mark.parametrize("name", NEXUS)
def test_nexus_worlds_use_the_thesis_formation_and_limits(name: str) -> None:
    """SPEC §6: 4 robots in the 0.8 m square, cycle graph, the thesis' velocity profile; a body disc
    that covers the 0.425 x 0.375 m Nexus base."""
    s = load_scenario(name)
    assert s.n_robots == 4
    p = s.formation.positions
    assert [math.dist(p[i], p[(i + 1) % 4]) for i in range(4)] == pytest.approx([0.8] * 4)
    assert math.dist(p[0], p[2]) == pytest.approx(0.8 * math.sqrt(2))
    assert sorted(tuple(sorted(e)) for e in s.formation.edge_list()) == [(0, 1), (0, 3), (1, 2), (2, 3)]
    assert s.robots.radius >= math.hypot(0.425 / 2, 0.375 / 2)
    a = s.actuator
    assert (a.max_speed, a.max_accel, a.deadzone, a.min_speed) == (0.7, 1.0, 0.03, 0.1)
    # the bodies of neighbours do not trigger robot-robot avoidance while in formation
    assert 0.8 - 2 * s.robots.radius > s.controller.robot_safe_distance


def test_exp1_drives_the_boundary_of_a_2m_square() -> None:
    s = load_scenario("exp1-square")
    assert not s.world.obstacles
    w = s.goal.waypoints
    assert w is not None and w[0] == w[-1] == (0, 0)
    legs = [math.dist(w[k], w[k + 1]) for k in range(len(w) - 1)]
    assert legs == pytest.approx([2.0, 2.0, 2.0, 2.0])


def test_exp4_corridor_is_2m_wide_and_cannot_be_bypassed() -> None:
    s = load_scenario("exp4-narrow-corridor")
    boxes = [o.polygon for o in s.world.obstacles if o.polygon is not None]
    inner = sorted({min(abs(v[1]) for v in b) for b in boxes})
    assert inner == [1.0]  # every box starts 1 m from the centre line: a 2 m corridor
    # walls from the corridor mouth out to |y| = 6 close the way around it
    walls = [o.segment for o in s.world.obstacles if o.segment is not None]
    assert sorted(max(abs(w.from_[1]), abs(w.to[1])) for w in walls) == [6, 6]


def test_doorway_is_a_2m_gap() -> None:
    s = load_scenario("doorway")
    ends = sorted(
        min((o.segment.from_[1], o.segment.to[1]), key=lambda y: abs(y - 0.3))
        for o in s.world.obstacles
        if o.segment
    )
    assert ends[1] - ends[0] == pytest.approx(2.0)


def test_crossing_obstacles_move_across_the_path() -> None:
    s = load_scenario("crossing")
    assert len(s.world.obstacles) == 3 and all(o.is_moving for o in s.world.obstacles)
    for o in s.world.obstacles:
        assert o.motion is not None and o.motion.waypoints is not None
        ys = [y for _, y in o.motion.waypoints]
        assert min(ys) < 0 < max(ys)

"""The ``payload`` scenario section: defaults, path-named errors, the geometry rules, the acceleration cap."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from omniform.config import ScenarioError, load_scenario, scenario_from_dict
from omniform.config.payload import (
    edge_error_bound,
    formation_error_bound,
    hull_depth,
    plate_frame,
    support_margin,
)

SQUARE: dict[str, Any] = {
    "robots": {"start": [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]], "radius": 0.29},
    "formation": {
        "positions": [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]],
        "edges": [[0, 1], [1, 2], [2, 3], [3, 0]],
    },
    "goal": {"position": [5, 0]},
}


def with_payload(**payload: Any) -> dict[str, Any]:
    d = copy.deepcopy(SQUARE)
    d["payload"] = payload
    return d


def error_of(data: dict[str, Any]) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    return str(info.value)


def test_absent_means_no_payload() -> None:
    assert scenario_from_dict(copy.deepcopy(SQUARE)).payload is None


def test_defaults_and_every_robot_supports() -> None:
    s = scenario_from_dict(with_payload(size=[1, 1, 0.02]))
    pl = s.payload
    assert pl is not None
    assert (pl.mass, pl.friction, pl.offset, pl.robots, pl.limit_accel) == (5.0, 0.5, (0.0, 0.0), None, True)
    assert pl.friction_accel == pytest.approx(0.5 * 9.81)


def test_unknown_key_is_named_with_suggestion() -> None:
    msg = error_of(with_payload(size=[1, 1, 0.02], frction=0.3))
    assert msg == "payload.frction: unknown key; did you mean 'friction'?"


@pytest.mark.parametrize("bad", [math.nan, math.inf])
@pytest.mark.parametrize(
    ("key", "value", "path"), [("mass", None, "payload.mass"), ("size", 2, "payload.size[2]")]
)
def test_non_finite_numbers_rejected(bad: float, key: str, value: Any, path: str) -> None:
    d = with_payload(size=[1, 1, 0.02])
    if value is None:
        d["payload"][key] = bad
    else:
        d["payload"][key][value] = bad
    assert error_of(d).startswith(f"{path}: must be a finite number")


@pytest.mark.parametrize(
    ("payload", "expected"),
    [
        ({"size": [1, 1]}, "payload.size: expected [length, width, height] in m, got [1, 1]"),
        ({"size": [1, 0, 0.02]}, "payload.size: extents must be > 0"),
        ({"size": [1, 1, 0.02], "mass": 0}, "payload.mass: must be > 0, got 0"),
        ({"size": [1, 1, 0.02], "friction": -0.1}, "payload.friction: must be > 0, got -0.1"),
        ({"size": [1, 1, 0.02], "robots": [0, 1]}, "payload.robots: needs at least 3 robots"),
        ({"size": [1, 1, 0.02], "robots": [0, 1, 1]}, "payload.robots[2]: robot 1 is listed twice"),
        (
            {"size": [1, 1, 0.02], "robots": [0, 1, 9]},
            "payload.robots[2]: robot 9 does not exist (robots are 0..3)",
        ),
    ],
)
def test_bad_values_are_named(payload: dict[str, Any], expected: str) -> None:
    assert expected in error_of(with_payload(**payload))


def test_robot_outside_the_footprint_is_named() -> None:
    # a 0.7 m long plate: every robot of the 0.8 m square sits 0.4 m from its centre along x
    msg = error_of(with_payload(size=[0.7, 1, 0.02]))
    lines = msg.splitlines()
    assert len(lines) == 4
    assert lines[0].startswith(
        "payload.offset: robot 0 (desired position (0.4, -0.4)) is not under the payload"
    )
    assert "outside the 0.7 x 1 m footprint" in lines[0]


def test_offset_that_moves_the_footprint_off_robots() -> None:
    msg = error_of(with_payload(size=[1, 1, 0.02], offset=[0.2, 0]))
    assert [line.split(":")[1].strip().split(" (")[0] for line in msg.splitlines()] == ["robot 2", "robot 3"]


def test_centre_of_mass_outside_the_support_polygon() -> None:
    # robots 0, 1, 2 form a right triangle whose hypotenuse runs through the desired centroid
    msg = error_of(with_payload(size=[1, 1, 0.02], robots=[0, 1, 2]))
    assert msg.startswith("payload.offset: the payload's centre of mass (offset (0, 0) m")
    assert "not inside the support polygon" in msg and "(depth 0 m)" in msg
    # moved by (5, 5) cm towards robot 1 it is inside, 0.1 / sqrt(2) m from the hypotenuse x + y = 0;
    # robot 2 is then 5 cm from the footprint's edge, the smaller margin
    ok = scenario_from_dict(with_payload(size=[1, 1, 0.02], robots=[0, 1, 2], offset=[0.05, 0.05]))
    assert hull_depth(plate_frame(ok)) == pytest.approx(0.1 / math.sqrt(2))
    assert support_margin(ok) == pytest.approx(0.05)


def test_collinear_support_is_explained() -> None:
    d = with_payload(size=[3, 1, 0.02], robots=[0, 1, 2])
    d["robots"]["start"] = d["formation"]["positions"] = [[-1, 0], [0, 0], [1, 0], [0, 2]]
    d["formation"]["edges"] = [[0, 1], [1, 2], [2, 3], [3, 0]]
    assert "(they lie on one line)" in error_of(d)


def test_hull_depth_against_closed_forms() -> None:
    square = [[1, 1], [-1, 1], [-1, -1], [1, -1]]
    assert hull_depth(square) == pytest.approx(1.0)
    # order and inner points do not matter
    assert hull_depth([[0.2, 0.1], *square[::-1], [0, 0.5]]) == pytest.approx(1.0)
    # the origin outside a shifted square: negative
    assert hull_depth([[x + 3, y] for x, y in square]) < 0
    # equilateral triangle around the origin: depth = inradius = side / (2 sqrt 3)
    tri = [[math.cos(a), math.sin(a)] for a in (0.3, 0.3 + 2 * math.pi / 3, 0.3 + 4 * math.pi / 3)]
    assert hull_depth(tri) == pytest.approx(math.sqrt(3) / (2 * math.sqrt(3)))


def test_margin_and_formation_error_bound_of_the_plate_on_the_square() -> None:
    s = scenario_from_dict(with_payload(size=[1, 1, 0.02]))
    # footprint margin 0.5 - 0.4 = 0.1 m; support margin (depth of the centre in the square) 0.4 m
    assert support_margin(s) == pytest.approx(0.1)
    # the 4-cycle: lambda_2 = 2, E = 4 -> e_f < 0.1 * sqrt(2 / 4)
    assert formation_error_bound(s) == pytest.approx(0.1 / math.sqrt(2))


def test_edge_error_bound_keeps_every_robot_within_the_margin_under_the_rigid_fit() -> None:
    s = scenario_from_dict(with_payload(size=[1, 1, 0.02]))
    # the 4-cycle: hop distances 1 (4 pairs) and 2 (2 pairs): W = 12, |S| = 4 -> b = 0.1 sqrt(4/12)
    b = edge_error_bound(s)
    assert b == pytest.approx(0.1 / math.sqrt(3))
    # Claim 4 checked on random deformations whose largest edge error is just below b: the
    # residuals of the best rigid fit (Kabsch, by SVD here) stay below delta = 0.1 m
    rng = np.random.default_rng(7)
    q = np.array(SQUARE["formation"]["positions"], dtype=float)
    edges = np.array(SQUARE["formation"]["edges"])
    worst = 0.0
    for _ in range(2000):
        e = rng.normal(size=(4, 2)) * rng.uniform(0.1, 3.0, size=(4, 1))
        e *= 0.999 * b / np.linalg.norm(e[edges[:, 0]] - e[edges[:, 1]], axis=1).max()
        p = q + e
        pc, qc = p - p.mean(axis=0), q - q.mean(axis=0)
        u, _, vt = np.linalg.svd(qc.T @ pc)
        d = np.sign(np.linalg.det(u @ vt))
        rot = u @ np.diag([1.0, d]) @ vt  # qc @ rot best matches pc
        worst = max(worst, float(np.linalg.norm(pc - qc @ rot, axis=1).max()))
    assert worst < support_margin(s)
    # not slack: some deformation within the bound moves a robot by more than half the margin
    assert worst > 0.5 * support_margin(s)
    # a hexagon on its ring and three diameters: W = 6 + 3 + 6 * 4 = 33 over 6 robots
    ring = [[math.cos(k * math.pi / 3), math.sin(k * math.pi / 3)] for k in range(6)]
    hexa = copy.deepcopy(with_payload(size=[2.4, 2.2, 0.02]))
    hexa["robots"] = {"start": ring, "radius": 0.2}
    ring_edges = [[k, (k + 1) % 6] for k in range(6)] + [[0, 3], [1, 4], [2, 5]]
    hexa["formation"] = {"positions": ring, "edges": ring_edges}
    h = scenario_from_dict(hexa)
    assert edge_error_bound(h) == pytest.approx(support_margin(h) * math.sqrt(6 / 33))


def test_acceleration_capped_at_the_friction_limit() -> None:
    low = scenario_from_dict(with_payload(size=[1, 1, 0.02], friction=0.05))
    assert low.actuator.max_accel == pytest.approx(0.05 * 9.81)
    # a limit below mu g stays, and limit_accel: false keeps the actuator as written
    assert scenario_from_dict(with_payload(size=[1, 1, 0.02])).actuator.max_accel == 1.0
    kept = scenario_from_dict(with_payload(size=[1, 1, 0.02], friction=0.05, limit_accel=False))
    assert kept.actuator.max_accel == 1.0
    d = with_payload(size=[1, 1, 0.02], friction=0.05)
    d["actuator"] = {"max_accel": None}
    assert scenario_from_dict(d).actuator.max_accel == pytest.approx(0.05 * 9.81)


def test_override_from_the_command_line() -> None:
    s = load_scenario("exp2-two-obstacles", ["payload={size: [1, 1, 0.02], mass: 3}"])
    assert s.payload is not None and s.payload.mass == 3.0

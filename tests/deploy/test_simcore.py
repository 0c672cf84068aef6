"""The bridge's ROS-free simulation: actuation, command timeout, frames, scoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.config import scenario_from_dict
from omniform.deploy.ros2.simcore import SimCore, SimSettings


def _scenario(**kw: object) -> object:
    d = {
        "name": "t",
        "robots": {"start": [[0.0, 0.0], [5.0, 0.0]], "radius": 0.2},
        "formation": {"positions": [[0.0, 0.0], [5.0, 0.0]]},
        "goal": {"position": [20.0, 0.0]},
        "sim": {"dt": 0.01, "t_max": 30.0},
    }
    d.update(kw)
    return scenario_from_dict(d)


def test_commanded_robot_follows_the_actuator_profile() -> None:
    core = SimCore(_scenario())
    for _ in range(100):
        core.set_command(0, 0.5, 0.0, 0.0)
        core.step()
    # v_k = min(0.01 k, 0.5) under the 1 m/s² limit, p += v_k dt: 0.01² Σ_{k≤50} k + 50 · 0.5 · 0.01
    expected = 0.0001 * sum(range(1, 51)) + 50 * 0.5 * 0.01
    assert core.p[0, 0] == pytest.approx(expected, abs=1e-9)
    assert core.p[0, 1] == pytest.approx(0.0, abs=1e-12)
    assert core.path_length[0] == pytest.approx(expected, abs=1e-9)
    assert core.p[1, 0] == 5.0  # never commanded


def test_stale_command_brakes_to_zero() -> None:
    core = SimCore(_scenario(), SimSettings(cmd_timeout=0.5))
    core.set_command(0, 0.5, 0.0, 0.0)
    for _ in range(200):  # 2 s with the command sent once at t = 0
        core.step()
    assert core.v[0, 0] == pytest.approx(0.0, abs=1e-12)
    # moving while fresh (0.5 s: 0.5 m/s reached at 0.5 s), then braking at 1 m/s² for 0.5 s
    assert 0.2 < core.p[0, 0] < 0.5


def test_body_frame_command_is_rotated_by_the_heading() -> None:
    core = SimCore(_scenario(), SimSettings(yaw0=math.pi / 2))
    for _ in range(100):
        core.set_command(0, 0.3, 0.0, 0.0)
        core.step()
    assert core.p[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert core.p[0, 1] > 0.2


def test_robots_driven_into_each_other_collide() -> None:
    core = SimCore(_scenario())
    while not core.done:
        core.set_command(0, 0.7, 0.0, 0.0)
        core.set_command(1, -0.7, 0.0, 0.0)
        core.step()
    res = core.result()
    assert res["failure"] == "collision"
    assert res["collided_robots"] == [0, 1]
    assert res["min_robot_separation"] < 0.4
    # 4.6 m of gap closed by two robots at ≤ 0.7 m/s (0.35 s to accelerate): at least 3.3 s
    assert core.t > 3.3


def test_obstacle_hit_and_scan_sees_it() -> None:
    s = _scenario(world={"obstacles": [{"circle": {"center": [2.0, 0.0], "radius": 0.5}}]})
    core = SimCore(s, SimSettings())
    r = core.scan()
    # beam 180 looks along +x: the circle's near side is 1.5 m away (1 % noise, 1 % dropouts)
    ahead = r[0, 178:183]
    assert np.nanmin(np.where(np.isfinite(ahead), ahead, np.nan)) == pytest.approx(1.5, rel=0.05)
    while not core.done:
        core.set_command(0, 0.5, 0.0, 0.0)
        core.step()
    assert core.result()["failure"] == "collision"
    assert core.p[0, 0] == pytest.approx(2.0 - 0.5 - 0.2, abs=0.01)


def test_a_cut_corner_is_a_waypoint_failure_with_its_deviation() -> None:
    # both robots drive the diagonal from (0, 0) to (1, 1) (the centroid too) while the goal path is
    # (0, 0) → (1, 0) → (1, 1): a point (x, x) is min(x, 1 − x) from that polyline, 0.5 m at most,
    # and it never comes nearer than √2/2 m to the corner (1, 0), outside the 0.25 m waypoint radius
    s = _scenario(
        robots={"start": [[-0.5, 0.0], [0.5, 0.0]], "radius": 0.2},
        formation={"positions": [[-0.5, 0.0], [0.5, 0.0]]},
        goal={"waypoints": [[1.0, 0.0], [1.0, 1.0]], "tolerance": 0.1},
        sim={"dt": 0.01, "t_max": 20.0},
    )
    core = SimCore(s)
    while not core.done:
        c = core.p.mean(axis=0)
        v = 0.2 * (np.array([1.0, 1.0]) - c) / max(np.hypot(*(np.array([1.0, 1.0]) - c)), 0.2)
        for i in range(2):
            core.set_command(i, v[0], v[1], 0.0)
        core.step()
    r = core.result()
    assert r["failure"] == "waypoint" and not r["success"]
    assert r["waypoints_missed"] == 1
    assert r["max_path_deviation"] == pytest.approx(0.5, abs=0.01)
    np.testing.assert_allclose(r["failure_position"], [1.0, 1.0], atol=0.1)
    # a point goal has neither
    r0 = SimCore(_scenario()).result()
    assert r0["max_path_deviation"] is None and r0["waypoints_missed"] is None

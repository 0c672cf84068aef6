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

"""The payload on the ROS side (issue 19): the agent reports the bounds it keeps, the bridge's
simulation carries the payload in its kinematic form. ROS-free: the agent core and the bridge's
episode, as the nodes drive them."""

from __future__ import annotations

import math

import pytest

from omniform.config import load_scenario
from omniform.deploy.ros2.agent_params import REPORTED, reported
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.cli import _ros_args
from omniform.deploy.ros2.core import AgentCore

G = 9.81  # the payload model's g (config.payload.GRAVITY, docs/transport.md)
#: exp2-plate's geometry: robots at (±0.4, ±0.4) under a 1 m × 1 m plate
PROFILE_OFF = ["actuator.max_accel=null", "actuator.deadzone=0", "actuator.min_speed=0"]


def test_agent_reports_the_payload_bounds() -> None:
    s = load_scenario("exp2-plate")
    # by hand: support margin δ = 0.5 − 0.4 = 0.1 m; the 4-cycle has λ₂ = 2 and E = 4 edges, so the
    # bound is 0.1 · sqrt(2 / 4); the acceleration limit 1 m/s² is under μ g = 4.9 m/s²
    # the edge bound its filter keeps (B5): 0.1 · sqrt(4 / 12), hop distances 1, 1, 1, 1, 2, 2
    want = {
        "payload_formation_bound": 0.1 * math.sqrt(0.5), "payload_edge_bound": 0.1 / math.sqrt(3),
        "payload_max_accel": 1.0,
    }
    assert reported(s) == pytest.approx(want)
    st = AgentCore(s, AgentSettings(robot=2)).status(0.0)
    bounds = {"formation_bound": 0.070711, "edge_bound": 0.057735, "max_accel": 1.0}
    assert st["payload"] == pytest.approx(bounds)
    loose = load_scenario("exp2-plate", ["payload.hold_formation=false"])
    assert reported(loose)["payload_edge_bound"] == -1.0
    # a slippery plate (μ 0.05): the commands' limit is μ g, which the status reports
    slippery = load_scenario("exp2-plate", ["payload.friction=0.05"])
    assert reported(slippery)["payload_max_accel"] == pytest.approx(0.05 * G)
    core = AgentCore(slippery, AgentSettings(robot=0))
    assert core.status(0.0)["payload"]["max_accel"] == pytest.approx(0.05 * G)
    assert core.limit.max_accel == pytest.approx(0.05 * G)  # what cmd_vel keeps


def test_without_a_payload_the_reports_say_none() -> None:
    s = load_scenario("exp2-two-obstacles")
    assert reported(s) == dict.fromkeys(REPORTED, -1.0)
    assert AgentCore(s, AgentSettings(robot=0)).status(0.0)["payload"] is None


def test_the_reported_parameters_cannot_be_set() -> None:
    with pytest.raises(ValueError, match="payload_formation_bound: read-only"):
        _ros_args(["payload_formation_bound:=1.0"])
    assert _ros_args(["status_rate:=5.0"]) == ["--ros-args", "-p", "status_rate:=5.0"]


def _drive(sim: BridgeSim, velocity: list[tuple[float, float]], steps: int) -> None:
    for _ in range(steps):
        for i, (vx, vy) in enumerate(velocity):
            sim.set_command(i, vx, vy, 0.0)
        sim.step()


def test_bridge_carries_the_payload_through_a_rigid_motion() -> None:
    # the rate limit at μ g (payload.limit_accel, the default) keeps the plate from slipping
    s = load_scenario("exp2-plate", ["robots.start_noise_sd=0", *PROFILE_OFF])
    sim = BridgeSim(s)
    _drive(sim, [(0.3, 0.1)] * 4, 200)  # the whole square at the same velocity for 2 s
    res = sim.result()
    assert res.extras["payload_dropped"] is False
    assert res.extras["payload_max_offset"] == pytest.approx(0.0, abs=1e-9)
    assert res.extras["payload_min_margin"] == pytest.approx(0.1, abs=1e-9)


def test_bridge_drops_the_payload_when_the_square_spreads() -> None:
    s = load_scenario("exp2-plate", ["robots.start_noise_sd=0", *PROFILE_OFF, "payload.limit_accel=false"])
    sim = BridgeSim(s)
    # every robot straight away from the centre at 0.3 m/s per axis (no rate limit): the best rigid fit
    # stays put and the corners leave the plate's edge (0.5 m) once 0.4 + 0.3 · 0.01 k > 0.5, at step
    # k = 34 (t = 0.34 s)
    starts = [(0.4, -0.4), (0.4, 0.4), (-0.4, 0.4), (-0.4, -0.4)]
    _drive(sim, [(0.3 * math.copysign(1, x), 0.3 * math.copysign(1, y)) for x, y in starts], 60)
    assert sim.position[0, 0] == pytest.approx(0.4 + 0.3 * 0.6)  # the command is the velocity
    res = sim.result()
    assert res.extras["payload_dropped"] is True and res.extras["payload_drop_cause"] == "footprint"
    assert res.extras["payload_drop_time"] == pytest.approx(0.34)

"""The Nexus velocity profile and the mecanum kinematics."""

import math

import numpy as np
import pytest

from omniform.models.actuator import actuate, velocity_profile
from omniform.models.mecanum import body_twist, wheel_speeds


def test_velocity_profile_parts():
    s = np.array([0.0, 0.02, 0.0299, 0.06, 0.1, 0.35, 0.7, 2.0])
    out = velocity_profile(s)
    assert out[:3] == pytest.approx([0.0, 0.0, 0.0])
    assert out[3] == pytest.approx(0.1, abs=2e-3)  # lifted to the 0.1 m/s minimum
    assert out[4:6] == pytest.approx([0.1, 0.35])  # passes unchanged
    assert out[6:] == pytest.approx([0.7, 0.7])  # saturated
    # the S-curve is monotone and starts at the command itself at the deadzone (no jump to 0.1)
    fine = velocity_profile(np.linspace(0.03, 0.1, 200))
    assert np.all(np.diff(fine) >= -1e-12)
    assert fine[0] == pytest.approx(0.03)


def test_actuator_keeps_direction_and_limits_acceleration():
    dt = 0.01
    vx = vy = 0.0
    for _ in range(30):
        vx, vy = actuate(3.0, 4.0, vx, vy, dt, True, 0.03, 0.1, 0.7, 1.0, 0.0025)
    # 30 steps at 1 m/s² from rest: 0.3 m/s along (3, 4)/5
    assert math.hypot(vx, vy) == pytest.approx(0.3)
    assert vy / vx == pytest.approx(4 / 3)
    for _ in range(100):
        vx, vy = actuate(3.0, 4.0, vx, vy, dt, True, 0.03, 0.1, 0.7, 1.0, 0.0025)
    assert math.hypot(vx, vy) == pytest.approx(0.7)


def test_actuator_off_passes_command():
    assert actuate(3.0, -4.0, 0.0, 0.0, 0.01, False, 0.03, 0.1, 0.7, 1.0, 0.0025) == (3.0, -4.0)


def test_mecanum_inverse_kinematics_hand_values():
    # pure forward 0.5 m/s: every wheel 0.5/0.05 = 10 rad/s
    assert wheel_speeds(np.array([0.5, 0.0])) == pytest.approx([10, 10, 10, 10])
    # pure left 0.2 m/s: FL −4, FR +4, RL +4, RR −4
    assert wheel_speeds(np.array([0.0, 0.2])) == pytest.approx([-4, 4, 4, -4])
    # pure rotation 1 rad/s: (l_x + l_y) ω / r = 0.3/0.05 = 6
    assert wheel_speeds(np.array([0.0, 0.0]), 1.0) == pytest.approx([-6, 6, -6, 6])


def test_mecanum_round_trip():
    rng = np.random.default_rng(1)
    v = rng.normal(size=(50, 2))
    om = rng.normal(size=50)
    tw = body_twist(wheel_speeds(v, om))
    assert tw[:, :2] == pytest.approx(v)
    assert tw[:, 2] == pytest.approx(om)

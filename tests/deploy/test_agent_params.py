"""The agent node's ROS parameters: what they parse to, and a clear error for a bad one."""

from __future__ import annotations

import array
import os
import re
import subprocess
import sys

import pytest

from omniform.config import load_scenario
from omniform.deploy.ros2 import agent_params
from omniform.deploy.ros2.env import dds_environment


def _parse(**given: object) -> tuple:
    values = {**agent_params.defaults(load_scenario("wall-gap")), **given}
    return agent_params.parse(2, values.__getitem__)


def test_parameters_become_the_agent_settings() -> None:
    # what rcl hands over for `control_rate:=40`, `broadcast_motion:=false`, `odom_origin:=[1, 2, 0.5]`
    settings, node = _parse(
        control_rate=40,
        broadcast_motion=False,
        odom_origin=array.array("d", [1.0, 2.0, 0.5]),
        sample_gain=0.5,
    )
    assert settings.robot == 2 and settings.control_rate == 40.0 and settings.broadcast_motion is False
    assert settings.odom_origin == (1.0, 2.0, 0.5) and settings.sample_gain == 0.5
    assert settings.lidar is None  # the scenario's sensing.lidar until the first scan says otherwise
    assert node.lidar_mount == (0.0, 0.0, 0.0) and node.shroud_radius == 0.1
    defaults, _ = _parse()
    assert defaults.broadcast_motion is None and defaults.sample_gain is None and defaults.centroid is None


def test_the_lidar_parameters_default_to_the_scenario_lidar() -> None:
    s = load_scenario("wall-gap", ["sensing.lidar.shroud_radius=0.12", "sensing.lidar.mount_offset=[0.05,0]"])
    d = agent_params.defaults(s)
    assert d["shroud_radius"] == 0.12 and d["lidar_mount"] == [0.05, 0.0, 0.0]


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("neighbour_timeout", "abc", "parameter neighbour_timeout: expected a finite number (s), got 'abc'"),
        ("control_rate", True, "parameter control_rate: expected a finite number (Hz)"),
        ("odom_origin", [1.0, 2.0], "parameter odom_origin: expected [x, y, yaw]"),
        ("broadcast_motion", "maybe", "parameter broadcast_motion must be '', 'true' or 'false'"),
        ("watchdog_rate", 0.0, "parameter watchdog_rate: expected a rate > 0 Hz"),
        ("prior", 3, "parameter prior: expected text"),
    ],
)
def test_a_bad_parameter_is_named(name: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        _parse(**{name: value})


def test_bad_parameters_on_the_command_line_exit_2_with_their_name() -> None:
    base = [
        sys.executable,
        "-m",
        "omniform.cli.main",
        "ros",
        "agent",
        "--robot",
        "0",
        "--scenario",
        "wall-gap",
    ]
    env = dds_environment(domain_id=20 + (os.getpid() * 3 + 11) % 80)
    for param, message in (
        ("neighbour_timeout:=abc", "parameter neighbour_timeout: expected a finite number"),
        ("neighbour_timout:=2.0", "--param neighbour_timout: no such parameter of the agent"),
        ("scan_timeout:=-1", "scan_timeout must be a positive finite number"),
    ):
        out = subprocess.run([*base, "--param", param], capture_output=True, text=True, timeout=120, env=env)
        assert out.returncode == 2, out.stderr[-2000:]
        assert message in out.stderr and "Traceback" not in out.stderr, out.stderr[-2000:]

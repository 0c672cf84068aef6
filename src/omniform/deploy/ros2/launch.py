"""``omniform ros launch``: the bridge plus one agent process per robot, over DDS, with an optional bag.

Order: the launcher's own node (status monitor and, with ``--bag``, the recorder) comes up first,
then one ``omniform ros agent`` process per robot; once every agent reports on its status topic the
bridge (``omniform ros sim``) starts. When the bridge ends the run (success, collision, stall,
timeout) or on Ctrl-C / SIGTERM, the launcher stops the bridge first (which writes the summary),
then the agents (SIGINT: each sends a last zero command), escalating to SIGKILL after a grace time,
closes the bag and prints the summary: the SPEC §4 keys plus ``ros`` (bridge measurements),
``agents`` (each agent's scan-to-command latency and counts) and ``bag`` (messages per topic).

Fault injection for tests and demonstrations: ``kill=[(robot, t)]`` SIGKILLs that robot's agent
when the simulation clock passes t, as if its computer died. The agents are not told: their
teammates find out by the silence (docs/ros2.md, "A robot that dies"). The bridge is (its scenario
gets the kills as ``comms.failures``, :func:`kill_overrides`): from t it ignores the robot's
commands and brakes its body, waits for it no more in lockstep, and scores the run on the
survivors, as the simulators do.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy

from omniform.deploy.ros2.env import Spinner, apply_environment, dds_environment, ros_session

log = logging.getLogger("omniform.ros.launch")

__all__ = ["LaunchOptions", "launch"]


@dataclass
class LaunchOptions:
    """What ``omniform ros launch`` runs.

    Attributes:
        scenario: a built-in scenario name or a YAML path (given to every process).
        overrides: ``KEY=VALUE`` scenario overrides (given to every process).
        domain_id: ROS_DOMAIN_ID of the run (None: keep the environment's).
        localhost: keep DDS discovery on this machine.
        rate: the bridge's real-time factor; 0 = lockstep, as fast as the agents.
        prefix: robot namespace prefix.
        bag: bag directory to record every topic to (MCAP), or None.
        kill: (robot, sim time) pairs: SIGKILL that agent when the sim clock passes the time.
        ready_timeout: wall seconds to wait for every agent to come up.
        grace: wall seconds a process gets to exit after SIGINT before SIGKILL.
        agent_args: extra arguments for every agent (e.g. ``--ros-args -p neighbour_timeout:=2``).
        bridge_overrides: the bridge's scenario overrides (None: ``overrides``; with kills,
            :func:`kill_overrides` adds them as ``comms.failures``).
    """

    scenario: str
    overrides: list[str] = field(default_factory=list)
    domain_id: int | None = None
    localhost: bool = True
    rate: float = 0.0
    prefix: str = "robot"
    bag: str | None = None
    kill: list[tuple[int, float]] = field(default_factory=list)
    ready_timeout: float = 60.0
    grace: float = 5.0
    agent_args: list[str] = field(default_factory=list)
    bridge_overrides: list[str] | None = None


def kill_overrides(ref: str, overrides: list[str], kill: list[tuple[int, float]]) -> list[str]:
    """The bridge's overrides for a run of scenario ``ref`` (a name or a path) with ``kill``
    (robot, t): ``overrides`` plus the kills as ``comms.failures`` (after the scenario's own), so
    the bridge treats a killed robot as dead from t. A controller without a reduced formation (the
    DWA) gets no failures: its team stops.

    Raises:
        ValueError: the failures are not a valid ``comms.failures`` (a robot that fails twice,
            fewer than two survivors), with the scenario's message.
    """
    from omniform.config import load_scenario

    scenario = load_scenario(ref, overrides)
    if not kill or scenario.controller.type != "reactive":
        return list(overrides)
    fails = [{"robot": int(f.robot), "at": float(f.at)} for f in scenario.comms.failures]
    fails += [{"robot": int(r), "at": float(t)} for r, t in kill]
    out = [*overrides, "comms.failures=" + json.dumps(fails)]
    load_scenario(ref, out)  # a robot that fails twice, fewer than two survivors: the scenario's error
    return out


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "omniform.cli.main", *args]


def _stop(proc: subprocess.Popen, grace: float) -> int:
    """SIGINT, then SIGKILL after ``grace`` s; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return int(proc.returncode)


class _Run:
    """One launch: the launcher's node (clock monitor, recorder), the agent and bridge processes."""

    def __init__(self, opts: LaunchOptions, n_robots: int, tmp: Path, stop: threading.Event):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from omniform.deploy.ros2.msgs import seconds

        self.opts = opts
        self.n = n_robots
        self.tmp = tmp
        self.stop = stop
        self.env = dds_environment(opts.domain_id, opts.localhost)
        self.sets = [a for s in opts.overrides for a in ("--set", s)]
        bridge = opts.overrides if opts.bridge_overrides is None else opts.bridge_overrides
        self.bridge_sets = [a for s in bridge for a in ("--set", s)]
        self.node = rclpy.create_node("omniform_launch")
        self.recorder = None
        if opts.bag:
            from omniform.deploy.ros2.recorder import BagRecorder

            self.recorder = BagRecorder(opts.bag, self.node, _known_topics(opts.prefix, n_robots))
        self.clock = 0.0

        def on_clock(m: Clock) -> None:
            self.clock = seconds(m.clock)

        self.node.create_subscription(
            Clock, "/clock", on_clock, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        )
        self.spinner = Spinner(self.node)
        self.agents: list[subprocess.Popen] = []
        self.bridge: subprocess.Popen | None = None
        self.codes: dict[str, int] = {}
        self.killed: list[int] = []
        self.killed_at: dict[str, float] = {}  # robot → the sim time the launcher saw when it killed

    def start_agents(self) -> None:
        """One ``omniform ros agent`` process per robot; returns once all are in the ROS graph."""
        o = self.opts
        for i in range(self.n):
            cmd = _cli(
                "ros", "agent", "--robot", str(i), "--scenario", o.scenario, "--prefix", o.prefix,
                "--sim-time", "--stats", str(self.tmp / f"agent{i}.json"), *self.sets, *o.agent_args,
            )  # fmt: skip
            self.agents.append(subprocess.Popen(cmd, env=self.env, start_new_session=True))
        ready: set[int] = set()
        end = time.monotonic() + o.ready_timeout
        while len(ready) < self.n and time.monotonic() < end and not self.stop.is_set():
            # an agent is up once its endpoints are in the graph (its timers run on /clock, which
            # only starts with the bridge, so it cannot announce itself on its status topic yet)
            ready.update(
                i
                for i in range(self.n)
                if self.node.count_publishers(f"/{o.prefix}{i}/cmd_vel") > 0
                and self.node.count_subscribers(f"/{o.prefix}{i}/scan") > 0
            )
            dead = [i for i, p in enumerate(self.agents) if p.poll() is not None]
            if dead:
                raise RuntimeError(
                    f"agent process of robot {dead[0]} exited with code {self.agents[dead[0]].returncode}"
                )
            self.stop.wait(0.1)
        if len(ready) < self.n and not self.stop.is_set():
            missing = sorted(set(range(self.n)) - ready)
            raise RuntimeError(f"agents {missing} did not come up within {o.ready_timeout:.0f} s")

    def run_bridge(self) -> None:
        """The bridge process, until it ends the run; kills agents at their ``kill`` times meanwhile."""
        o = self.opts
        cmd = _cli(
            "ros", "sim", o.scenario, "--rate", str(o.rate), "--prefix", o.prefix,
            "--summary", str(self.tmp / "summary.json"),
            "--subscribers", "2" if self.recorder is not None else "1", *self.bridge_sets,
        )  # fmt: skip
        self.bridge = subprocess.Popen(cmd, env=self.env, start_new_session=True, stdout=subprocess.DEVNULL)
        pending = sorted(o.kill, key=lambda k: k[1])
        while self.bridge.poll() is None and not self.stop.is_set():
            while pending and self.clock >= pending[0][1]:
                robot, _ = pending.pop(0)
                self.agents[robot].kill()
                self.killed.append(robot)
                self.killed_at[str(robot)] = round(self.clock, 3)
                log.info("killed the agent of robot %d at t = %.2f s", robot, self.clock)
            self.stop.wait(0.02)

    def close(self) -> dict[str, int] | None:
        """Stop the bridge first (it writes the summary), then the agents; close the bag (its
        messages per topic, or None without one)."""
        if self.bridge is not None:
            self.codes["bridge"] = _stop(self.bridge, self.opts.grace)
        for i, p in enumerate(self.agents):
            self.codes[f"agent{i}"] = _stop(p, self.opts.grace)
        time.sleep(0.3)  # the recorder gets the last zero commands and statuses
        bag = None
        if self.recorder is not None:
            self.recorder.settle()  # and writes whatever backlog its executor still holds
            bag = self.recorder.close()
        self.spinner.close()
        self.node.destroy_node()
        return bag

    def summary(self, bag: dict[str, int] | None) -> dict[str, Any]:
        """The bridge's summary with every agent's statistics, exit codes, kills and the bag."""
        f = self.tmp / "summary.json"
        if not f.exists():
            raise RuntimeError("the bridge ended without a summary (see its log above)")
        summary: dict[str, Any] = json.loads(f.read_text())
        agent_stats = []
        for i in range(self.n):
            a = self.tmp / f"agent{i}.json"
            agent_stats.append(
                json.loads(a.read_text()) if a.exists() else {"robot": i, "killed": i in self.killed}
            )
        summary["agents"] = agent_stats
        summary["exit_codes"] = self.codes
        summary["killed"] = self.killed
        summary["killed_at"] = self.killed_at
        if bag is not None:
            summary["bag"] = {"path": str(self.opts.bag), "messages": bag}
        return summary


def launch(opts: LaunchOptions, n_robots: int) -> dict[str, Any]:
    """Run the scenario with ``n_robots`` agent processes; returns the summary object."""
    if opts.bag and Path(opts.bag).exists():
        raise ValueError(f"bag {opts.bag} exists already; choose a new path")
    for robot, _ in opts.kill:
        if not 0 <= robot < n_robots:
            raise ValueError(f"cannot kill robot {robot}: the scenario has robots 0..{n_robots - 1}")
    apply_environment(opts.domain_id, opts.localhost)
    tmp = Path(tempfile.mkdtemp(prefix="omniform_ros_"))
    run: _Run | None = None
    bag = None
    with ros_session() as stop:
        try:
            run = _Run(opts, n_robots, tmp, stop)
            run.start_agents()
            if not stop.is_set():
                run.run_bridge()
        finally:
            if run is not None:
                bag = run.close()
    try:
        return run.summary(bag)
    finally:
        for f in tmp.iterdir():
            f.unlink()
        os.rmdir(tmp)


def _known_topics(prefix: str, n: int) -> dict[str, str]:
    """The run's topics and types, subscribed before anything publishes (discovery adds the rest)."""
    t = {
        "/clock": "rosgraph_msgs/msg/Clock",
        "/markers": "visualization_msgs/msg/MarkerArray",
        "/sim/status": "std_msgs/msg/String",
        "/tf": "tf2_msgs/msg/TFMessage",  # skipped by the recorder when tf2_msgs is not installed
        "/tf_static": "tf2_msgs/msg/TFMessage",
    }
    for i in range(n):
        ns = f"/{prefix}{i}"
        t.update(
            {
                f"{ns}/scan": "sensor_msgs/msg/LaserScan",
                f"{ns}/odom": "nav_msgs/msg/Odometry",
                f"{ns}/cmd_vel": "geometry_msgs/msg/Twist",
                f"{ns}/zeta": "geometry_msgs/msg/Vector3Stamped",
                f"{ns}/motion": "std_msgs/msg/Float64MultiArray",
                f"{ns}/status": "std_msgs/msg/String",
            }
        )
    return t

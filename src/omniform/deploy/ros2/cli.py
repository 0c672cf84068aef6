"""The ``omniform ros`` subcommands: ``agent``, ``sim`` and ``launch`` (see docs/ros2.md).

rclpy is imported only when a subcommand runs, so ``omniform`` works without the ``ros2`` extra and
says what to install when a ``ros`` subcommand needs it.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Any

log = logging.getLogger("omniform")

__all__ = ["add_subcommands"]


def _guard(fn: Any) -> Any:
    """Run the subcommand once rclpy and the message packages import; report a missing ROS install
    or a failed launch as an error message (exit 2 / 1)."""

    def run(args: argparse.Namespace) -> int:
        from omniform.deploy.ros2.env import RosUnavailableError, require_ros

        try:
            require_ros()
            return int(fn(args))
        except RuntimeError as exc:  # RosUnavailableError is one
            print(f"error: {exc}", file=sys.stderr)
            return 2 if isinstance(exc, RosUnavailableError) else 1

    return run


def _scenario(ref: str, sets: list[str] | None) -> Any:
    from omniform.config import load_scenario

    return load_scenario(ref, sets or ())


def _ros_args(params: list[str] | None) -> list[str]:
    """``--param NAME:=VALUE`` options as rclpy arguments (``--ros-args -p NAME:=VALUE ...``).

    Raises:
        ValueError: an option that is not NAME:=VALUE, or a name that is no parameter of the agent.
    """
    from omniform.deploy.ros2.agent_params import NAMES, REPORTED, unknown

    out: list[str] = []
    for p in params or []:
        name, sep, _ = p.partition(":=")
        if not sep:
            raise ValueError(f"--param expects NAME:=VALUE (e.g. neighbour_timeout:=2.0), got {p!r}")
        if unknown([name]):
            raise ValueError(f"--param {name}: no such parameter of the agent; available: {', '.join(NAMES)}")
        if name in REPORTED:
            raise ValueError(f"--param {name}: read-only, the scenario's payload section decides it")
        out += ["-p", p]
    return ["--ros-args", *out] if out else []


def _cmd_agent(args: argparse.Namespace) -> int:
    from omniform.deploy.ros2.agent_node import run_agent

    s = _scenario(args.scenario, args.set)
    run_agent(
        s,
        args.robot,
        prefix=args.prefix,
        sim_time=args.sim_time,
        ros_args=_ros_args(args.param),
        stats_path=args.stats,
    )
    return 0


def _sim_overrides(args: argparse.Namespace) -> list[str]:
    """The scenario keys ``omniform ros sim``'s own options stand for (``--lidar-rate``, ``--seed``)."""
    if args.lidar_rate is not None and not 1.0 <= args.lidar_rate <= 10.0:
        raise ValueError(f"--lidar-rate must be within 1..10 Hz (RPLidar A1), got {args.lidar_rate}")
    out = [] if args.lidar_rate is None else [f"sensing.lidar.rate_hz={args.lidar_rate}"]
    return out + ([] if args.seed is None else [f"sim.seed={args.seed}"])


def _cmd_sim(args: argparse.Namespace) -> int:
    from omniform.deploy.ros2.bridge_node import BridgeOptions, run_bridge
    from omniform.deploy.ros2.bridge_sim import BridgeSim

    if args.rate < 0:
        raise ValueError(f"--rate must be >= 0 (0 = lockstep), got {args.rate}")
    s = _scenario(args.scenario, [*(args.set or []), *_sim_overrides(args)])
    if args.odom_rate <= 0:
        raise ValueError(f"--odom-rate must be > 0, got {args.odom_rate}")
    if args.odom_rate * float(s.sim.dt) > 1.0 + 1e-9:
        raise ValueError(
            f"--odom-rate {args.odom_rate} Hz is faster than the physics step sim.dt = {s.sim.dt} s"
        )
    if args.live_port is not None and not 0 <= args.live_port <= 65535:
        raise ValueError(f"--live-port must be between 0 and 65535, got {args.live_port}")
    opts = BridgeOptions(
        prefix=args.prefix, rate=args.rate, odom_rate=args.odom_rate, wait_agents=args.wait,
        subscribers=args.subscribers, live_port=args.live_port,
    )
    summary = run_bridge(BridgeSim(s), opts, summary_path=args.summary)
    if args.json:
        print(json.dumps(summary))
    else:
        r = summary["results"][0]
        ros = summary["ros"]
        print(
            f"{s.name}: {'success' if r['success'] else r['failure']} at t = {ros['sim_time_s']} s "
            f"(real-time factor {ros['real_time_factor']})"
        )
    return 0


def _parse_kill(items: list[str] | None) -> list[tuple[int, float]]:
    out = []
    for k in items or []:
        robot, _, t = k.partition("@")  # without "@" t is "", not a number
        try:
            out.append((int(robot), float(t)))
        except ValueError:
            raise ValueError(f"--kill expects ROBOT@SECONDS (e.g. 2@5.0), got {k!r}") from None
    return out


def _cmd_launch(args: argparse.Namespace) -> int:
    from omniform.deploy.ros2.launch import LaunchOptions, kill_overrides, launch

    if args.rate < 0:
        raise ValueError(f"--rate must be >= 0 (0 = lockstep), got {args.rate}")
    s = _scenario(args.scenario, args.set)  # validate once here, before any process starts
    from omniform.deploy.ros2.agent_settings import AgentSettings, check_scenario
    from omniform.deploy.ros2.core import AgentCore

    check_scenario(s)
    _ros_args(args.param)  # the parameter names, before any process starts
    kills = _parse_kill(args.kill)
    for robot, _ in kills:
        if not 0 <= robot < s.n_robots:
            raise ValueError(f"cannot kill robot {robot}: the scenario has robots 0..{s.n_robots - 1}")
    # compile the agents' numba code once, into the on-disk cache, instead of in every agent process
    # at once (minutes on a fresh install with 4 agents on 2 cores); a second or so when cached
    AgentCore(s, AgentSettings(robot=0)).warm_up()
    opts = LaunchOptions(
        scenario=args.scenario,
        overrides=list(args.set or []),
        domain_id=args.domain_id,
        localhost=not args.network,
        rate=args.rate,
        prefix=args.prefix,
        bag=args.bag,
        kill=kills,
        agent_args=[a for p in args.param or [] for a in ("--param", p)],
        bridge_overrides=kill_overrides(args.scenario, list(args.set or []), kills),
    )
    summary = launch(opts, s.n_robots)
    if args.json:
        print(json.dumps(summary))
    else:
        r = summary["results"][0]
        ros = summary["ros"]
        lat = ros["scan_to_cmd_ms"]
        print(f"scenario   {summary['scenario']} over ROS 2 ({s.n_robots} agent processes + bridge)")
        print(
            f"result     {'success' if r['success'] else r['failure']}  t_goal {r['time_to_goal']}  "
            f"min separation {r['min_robot_separation']}  formation rmse {r['formation_rmse']}"
        )
        print(
            f"timing     sim {ros['sim_time_s']} s in {ros['wall_time_s']} s wall "
            f"(real-time factor {ros['real_time_factor']}); scan→cmd_vel median {lat['median']} ms, "
            f"p95 {lat['p95']} ms"
        )
        for e in ros["events"]:
            print(f"warning    robot {e['robot']} t={e['t']}: {e['message']}")
        if "bag" in summary:
            print(
                f"bag        {summary['bag']['path']} ({sum(summary['bag']['messages'].values())} messages)"
            )
    return 0


def add_subcommands(sub: Any) -> None:
    """Register ``ros`` (with ``agent``, ``sim``, ``launch``) on an argparse ``_SubParsersAction``."""
    ros = sub.add_parser("ros", help="run the controllers as ROS 2 nodes (needs the ros2 extra)")
    rsub = ros.add_subparsers(dest="ros_command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--prefix", default="robot", help="robot namespace prefix: /<prefix><i> (default robot)"
        )
        p.add_argument(
            "--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)"
        )

    p = rsub.add_parser("agent", help="one robot's controller node (namespace /<prefix><i>)")
    p.add_argument("--robot", type=int, required=True, help="robot index i in the scenario (from 0)")
    p.add_argument("--scenario", required=True, help="a built-in scenario name or a YAML file")
    p.add_argument("--sim-time", action="store_true", help="use /clock (use_sim_time), as under the bridge")
    p.add_argument("--stats", metavar="PATH", help="write latency and counts as JSON here on exit")
    common(p)
    p.add_argument(
        "--param",
        action="append",
        metavar="NAME:=VALUE",
        help="a ROS parameter of the node, e.g. neighbour_timeout:=2.0 (repeatable)",
    )
    p.set_defaults(func=_guard(_cmd_agent))

    p = rsub.add_parser("sim", help="the bridge: simulate a scenario's world for ROS 2 agents")
    p.add_argument("scenario", help="a built-in scenario name or a YAML file")
    p.add_argument(
        "--rate",
        type=float,
        default=1.0,
        help="real-time factor; 0 = lockstep with the agents (as fast as they answer); default 1",
    )
    p.add_argument(
        "--lidar-rate", type=float, help="scan rate in Hz (1..10), sets sensing.lidar.rate_hz (default 5.5)"
    )
    p.add_argument(
        "--odom-rate", type=float, default=50.0, help="odometry and /clock rate in Hz (default 50)"
    )
    p.add_argument("--seed", type=int, help="seed of the start draw and lidar noise, sets sim.seed")
    p.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the agents (default 30)")
    p.add_argument(
        "--subscribers", type=int, default=1,
        help="subscribers each robot's scan and odom need before the run starts (default 1: the agent)",
    )
    p.add_argument("--summary", metavar="PATH", help="write the run summary JSON here")
    p.add_argument("--json", action="store_true", help="print the run summary JSON on stdout")
    p.add_argument(
        "--live-port", type=int, metavar="PORT",
        help="also stream the world to Foxglove's WebSocket protocol on this port (docs/live.md)",
    )  # fmt: skip
    common(p)
    p.set_defaults(func=_guard(_cmd_sim))

    p = rsub.add_parser("launch", help="bridge + one agent process per robot; prints the run summary")
    p.add_argument("scenario", help="a built-in scenario name or a YAML file")
    p.add_argument("--bag", metavar="PATH", help="record every topic to this rosbag2 directory (MCAP)")
    p.add_argument("--rate", type=float, default=0.0, help="real-time factor; 0 = lockstep (default)")
    p.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID for the run (default: the environment's)")
    p.add_argument("--network", action="store_true", help="let DDS discovery leave localhost")
    p.add_argument(
        "--kill",
        action="append",
        metavar="ROBOT@SECONDS",
        help="fault injection: kill that robot's agent at that sim time (repeatable)",
    )
    p.add_argument("--json", action="store_true", help="print the run summary JSON on stdout")
    common(p)
    p.add_argument(
        "--param", action="append", metavar="NAME:=VALUE", help="a ROS parameter for every agent (repeatable)"
    )
    p.set_defaults(func=_guard(_cmd_launch))

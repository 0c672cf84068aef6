"""The agent's watchdog (thesis §2.10): when the robot must stop, what it warns about, its status.

The command brakes to zero (at ``actuator.max_accel``), with a warning, when the last scan or
odometry is older than its timeout, when the latest message of an input was unusable
(:mod:`~omniform.deploy.ros2.input_check`: ``scan_invalid``, ``blind``, ``odom_invalid``,
``odom_jump``, ``neighbour_invalid``), or when a graph neighbour has never been heard for
``neighbour_timeout`` (``neighbour_lost``). A neighbour heard before and then silent for
``neighbour_timeout`` is declared dead (:mod:`~omniform.deploy.ros2.rewire`): the robot holds still
for ``comms.rewire_hold`` (``rewiring``), then goes on in the reduced formation; a robot the team
declared dead stops for good (``declared_dead``), and so does one left without a live neighbour
(``neighbour_lost``). With the DWA, which has no reduced formation, a silent neighbour is
``neighbour_lost`` until it is heard again. A stopped robot says so in its broadcast (its halt
level), and every robot that hears a halted neighbour stops too (``neighbour_halted``), so the whole
formation stands still rather than driving into its stopped members. ``stalled`` (no progress
toward the goal for ``success.stall_time``) and ``unreachable`` (the robot's goal slot lies inside
an obstacle its lidar sees) are warnings only; a law that knows it cannot reach the goal (the DWA's
planner) stops it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from omniform.deploy.ros2 import rewire
from omniform.deploy.ros2.agent_settings import Warning_
from omniform.perception import NeighbourState

if TYPE_CHECKING:
    from omniform.deploy.ros2.core import AgentCore

__all__ = ["check", "fault", "halt_level", "status"]


def fault(core: AgentCore, t: float) -> str | None:
    """Why the robot stops on its own at time t (a stale or unusable input, a lost neighbour, no
    path), or None."""
    ws = _stops(core, t)
    if ws:
        return f"{ws[0].code}: {ws[0].message}"
    if core.agent.unreachable:
        return "the planner found no path to the goal"
    return None


def halt_level(core: AgentCore, t: float) -> int:
    """0 while moving; 1 when the robot stopped for its own reason (:func:`fault`); h + 1 when the
    nearest halted neighbour reports level h.

    The level is the hop distance to the fault, so a stop spreads through the whole (connected)
    formation instead of leaving the far robots driving into the stopped ones, and clears again when
    the fault does: a level is at most the graph's diameter D + 1 (the robot farthest from the
    fault), so relayed levels that no longer lead to a fault count up past it within D + 1 scans
    and lapse.
    """
    if core.odom.pose is None or core.scan_t == -math.inf:
        return 0
    if fault(core, t):
        return 1
    m = core.links.nearest_halt(_halts_since(core, t))
    return m + 1 if 0 < m <= core.diameter else 0


def _halts_since(core: AgentCore, t: float) -> float:
    """From when the neighbours' halt levels count at t: once a rewiring hold is over, the levels
    they sent during it were the hold's (every robot holds to the same end), not a fault; −inf
    otherwise."""
    end = core.team.hold_until
    return end if t >= end else -math.inf


def _stops(core: AgentCore, t: float) -> list[Warning_]:
    """The warnings of a stale or unusable input or a lost neighbour (each stops the robot)."""
    st = core.settings
    ws = []
    if t - core.scan_heard > st.scan_timeout:
        ws.append(
            Warning_(
                "scan_stale",
                f"no scan for {t - core.scan_heard:.2f} s: stopped; check the lidar driver and its USB/power",
            )
        )
    if t - core.odom_heard > st.odom_timeout:
        ws.append(
            Warning_(
                "odom_stale", f"no odometry for {t - core.odom_heard:.2f} s: stopped; check the base driver"
            )
        )
    # the latest message of an input was unusable (input_check): the last usable one is as old as
    # the fault, so the stale warnings above are for inputs that stopped arriving altogether
    ws.extend(core.faults.values())
    ws.extend(rewire.warnings(core, t))  # the hold after a death, or a robot left alone
    lost = core.links.lost(t, st.neighbour_timeout)
    if lost:
        who = ", ".join(map(str, lost))
        ws.append(
            Warning_(
                "neighbour_lost",
                f"neighbour lost: robot {who} not heard for > {st.neighbour_timeout:.1f} s; stopped",
            )
        )
    return ws


def check(core: AgentCore, t: float) -> tuple[bool, list[Warning_]]:
    """Watchdog at time t: (safe to move, active warnings). While it is not safe the node publishes
    the braking command (:meth:`AgentCore.brake`: toward zero at ``actuator.max_accel``)."""
    if core.odom.pose is None or core.scan_t == -math.inf:
        need = {"scan": core.scan_t == -math.inf, "odometry": core.odom.pose is None}
        waiting = Warning_(
            "waiting", "waiting for the first usable " + " and ".join(k for k, v in need.items() if v)
        )
        return False, [waiting, *core.faults.values()]
    ws = _stops(core, t)
    safe = not ws
    if not ws and halt_level(core, t) > 1:
        safe = False
        halted = ", ".join(map(str, core.links.halted(_halts_since(core, t))))
        ws.append(Warning_("neighbour_halted", f"stopped because robot {halted} stopped for safety"))
    law = core.agent
    at_goal = (
        law.goal_reached_reference
        and float(np.hypot(*(law.estimate - core.path[-1]))) <= core.scenario.goal.tolerance
    )
    since = core.loop.best_t
    if core.start_t is not None and not at_goal and t - since > core.scenario.success.stall_limit:
        ws.append(Warning_("stalled", f"no progress toward the goal for {t - since:.0f} s"))
    if core.scan.unreachable:
        ws.append(
            Warning_("unreachable", "the goal slot of this robot is inside an obstacle seen by the lidar")
        )
    if law.unreachable:
        safe = False
        ws.append(
            Warning_(
                "unreachable",
                "stopped: the planner finds no path to the goal on the map this robot has seen; "
                "give another goal",
            )
        )
    return safe, ws


def status(core: AgentCore, t: float) -> dict[str, Any]:
    """The status object published as JSON on ``<ns>/status``."""
    safe, ws = check(core, t)
    est = core.centroid_estimate()
    v = core.v_dwa
    state = "moving" if safe else "waiting" if ws and ws[0].code == "waiting" else "stopped"
    return {
        "robot": core.robot,
        "t": round(t, 3),
        # waiting: no usable scan and odometry yet; moving: commands from the law; stopped: a
        # warning that stops the robot is active (the command brakes to zero, then stays zero)
        "state": state,
        "warnings": [{"code": w.code, "message": w.message} for w in ws],
        "command": [round(float(x), 4) for x in core.limit.u],
        "ignored": dict(core.ignored),
        "controller": core.scenario.controller.type,
        # the formation gain this robot uses (control.gains), and the loop period it is bounded for
        "c_f": round(float(core.agent.c_f), 6),
        "loop_period_s": round(core.loop_period, 6),
        # with a payload: the formation error bound its geometry allows (m) and the commands'
        # acceleration limit (m/s², None: none) (docs/transport.md); None without a payload
        "payload": core.payload_bounds,
        # with a scenario comms loss or delay: messages heard, lost, waiting (link_faults); else None
        "comms": core.link_faults.status(),
        # the robots known dead (when, by whom), the hold, when this robot rewired, the edges added
        "team": core.team.report(),
        "zeta": [round(float(x), 4) for x in core.zeta],
        "v_dwa": None if v is None else [round(float(x), 4) for x in v],
        "centroid_estimate": None if est is None else [round(float(x), 4) for x in est],
        "neighbours_tracked": {
            str(j): NeighbourState(int(s)).name.lower()
            for j, s in zip(core.others, core.scan.states, strict=True)
        },
    }

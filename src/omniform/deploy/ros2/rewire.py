"""The agent's side of a teammate's death: detection, the news, the hold and the law on the reduced
graph (the rule and what the agent knows: :mod:`~omniform.deploy.ros2.team_view`).

:func:`detect` runs whenever the agent's clock moves (``AgentCore._pump``): a graph neighbour that
was heard and is silent for ``neighbour_timeout`` is declared dead. :func:`take_news` takes in a
neighbour's ``dead`` broadcast. Either way :func:`apply` then rebuilds the robot's law on the
graph the survivors run on (``TeamView.graph``), with the controller state carried over (ζ, γ, ρ,
the reference progress, the consensus correction: the state the hold froze), the neighbour rows
kept for the neighbours that stay, and a grace until the hold ends for a new neighbour to be
heard. The hold itself is a stop of the watchdog (:func:`warnings`: ``rewiring``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from omniform.deploy.ros2.agent_settings import Warning_
from omniform.deploy.ros2.sampled import graph_diameter
from omniform.formation.graph import neighbour_table

if TYPE_CHECKING:
    from omniform.deploy.ros2.core import AgentCore

__all__ = ["apply", "carry_state", "detect", "take_news", "warnings"]


def detect(core: AgentCore, t: float) -> None:
    """Declare dead, at time t, every graph neighbour heard before and silent for more than
    ``neighbour_timeout`` (only once the robot runs, and only where the team rewires)."""
    team = core.team
    if not team.enabled or core.start_t is None or team.me_dead:
        return
    links = core.links
    silent = [
        j
        for k, j in enumerate(links.neighbours)
        if links.ever[k] and t - links.heard[k] > core.settings.neighbour_timeout
    ]
    news = False
    for j in silent:
        news |= team.learn(j, t, core.robot)
    if news:
        apply(core, t)


def take_news(core: AgentCore, j: int, rows: Any) -> bool:
    """Graph neighbour j's ``dead`` broadcast (rows of ``team_view.DEAD_FIELDS``); a robot that is
    no live neighbour is not listened to. Returns False for a message that is not such rows
    (counted as ignored by the caller), True otherwise."""
    if j not in core.neighbours or j in core.team.dead:
        return True
    try:
        news = core.team.merge(rows)
    except (TypeError, ValueError):
        return False
    if news:
        apply(core, core.now)
    return True


def apply(core: AgentCore, t: float) -> None:
    """The law on the graph the survivors run on now, if it changed (rebuilt, state carried)."""
    team = core.team
    edges, weights = team.graph()
    if team.me_dead or edges == core.graph[0]:
        return
    old = core.agent
    core.graph = (edges, weights)
    core.build_law()
    carry_state(old, core.agent)
    core.loop.stop()  # the held observation is of the old neighbours; the hold stops it anyway
    new = list(core.agent.neighbours)
    for j in set(core.neighbours) - set(new):
        core.faults.pop(f"neighbour {j}", None)  # a dead robot's last bad message stops nobody
    core.links = core.links.carried(new, team.hold_until)
    core.neighbours = new
    core.relink()
    nbr, _, cnt = neighbour_table(team.n, np.asarray(edges, dtype=int).reshape(-1, 2), np.asarray(weights))
    core.diameter = graph_diameter(nbr, cnt)
    if team.rewired_at is None:
        team.rewired_at = t


def carry_state(old: Any, new: Any) -> None:
    """The controller state of law ``old`` into ``new``, the same law on another graph (the
    reactive law's state row and, where its parameters are the same, its safety filter).

    Raises:
        TypeError: laws without the reactive law's state (the DWA does not rewire).
    """
    if not (hasattr(old, "_state") and hasattr(new, "_state")):
        raise TypeError(f"cannot carry the state of {type(old).__name__} to {type(new).__name__}")
    new._state[:] = old._state
    new._next[:] = old._next
    new.estimate = old.estimate.copy()
    if np.array_equal(old.safety.prm, new.safety.prm):
        new.safety = old.safety


def warnings(core: AgentCore, t: float) -> list[Warning_]:
    """The warnings of a death that stop the robot at time t: ``declared_dead`` (the team dropped
    this robot), ``rewiring`` (the hold), ``neighbour_lost`` (no live neighbour left)."""
    team = core.team
    if not team.dead:
        return []
    if team.me_dead:
        at, by = team.dead[core.robot]
        return [
            Warning_(
                "declared_dead",
                f"robot {by} declared this robot dead at {at:.2f} s (it heard nothing from it for "
                f"neighbour_timeout): stopped for the rest of the run; the team goes on without it",
            )
        ]
    out = []
    if team.holding(t):
        who = ", ".join(f"robot {r} (by robot {by} at {d:.2f} s)" for r, (d, by) in sorted(team.dead.items()))
        added = ", ".join(f"{a}-{b}" for a, b, _ in team.added()) or "none"
        out.append(
            Warning_(
                "rewiring",
                f"declared dead: {who}; holding still until {team.hold_until:.2f} s while the team "
                f"rewires, then on to the goal without it (edges added: {added})",
            )
        )
    if not core.neighbours or team.n - len(team.dead) < 2:
        out.append(
            Warning_(
                "neighbour_lost",
                f"no live graph neighbour left (dead: {', '.join(map(str, sorted(team.dead)))}): stopped",
            )
        )
    return out

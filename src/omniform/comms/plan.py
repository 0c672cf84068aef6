"""What the engines need of a scenario's ``comms`` section, computed once per run.

* :func:`comms_params`: the channel's parameter vector (``comms.channel.C_*``);
* :func:`rewire_edges`: the edges the team adds when a failure splits the graph (the rule below);
* :class:`LinkPlan`: those plus each robot's failure step and the step from which each neighbour
  slot is scored, in the arrays the compiled engines read.

The rewiring rule (docs/comms.md): the failures are taken in the order of their ``at``; a dead
robot's edges are dropped; if the surviving robots' graph is then disconnected, edges are added
between the dead robot's surviving former neighbours, as a chain in index order (each with weight
1), which reconnects every piece that was connected through it. The desired positions p*_i of the
survivors stay. The added edges are in the neighbour table from the start (weight 0, appended
after every robot's own neighbours, so the slots of the scenario's graph keep their order); the
team switches them on when it declares the robot whose death creates them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from omniform.comms import channel as C  # noqa: N812
from omniform.config import Scenario

#: the failure step of a robot that never fails
NEVER = np.iinfo(np.int64).max // 4


def comms_params(scenario: Scenario) -> np.ndarray:
    """(C_SIZE,) the channel's parameter vector of a scenario (all zero when comms is off)."""
    c = scenario.comms
    out = np.zeros(C.C_SIZE)
    if not c.enabled:
        return out
    dt = float(scenario.sim.dt)
    loss = float(c.loss)
    out[C.C_ON] = 1.0
    out[C.C_LOSS] = loss
    if c.burst is not None:
        burst = float(c.burst)
        out[C.C_BURSTY] = 1.0
        out[C.C_P_BG] = 1.0 / burst
        out[C.C_P_GB] = loss / (burst * (1.0 - loss))
    out[C.C_DELAY] = float(c.delay)
    out[C.C_JITTER] = float(c.jitter)
    out[C.C_MAX_AGE] = c.age_limit
    out[C.C_DT] = dt
    out[C.C_HOLD] = float(c.rewire_hold)
    out[C.C_RING] = math.ceil((float(c.delay) + float(c.jitter)) / dt - 1e-9) + 1
    return out


def _connected(n: int, alive: set[int], edges: set[tuple[int, int]]) -> bool:
    if not alive:
        return True
    seen = {min(alive)}
    todo = [min(alive)]
    while todo:
        a = todo.pop()
        for i, j in edges:
            for x, y in ((i, j), (j, i)):
                if x == a and y in alive and y not in seen:
                    seen.add(y)
                    todo.append(y)
    return seen == alive


def rewire_edges(scenario: Scenario) -> list[tuple[int, int, int]]:
    """(i, j, dead) for every edge the rewiring rule adds, ``dead`` the robot whose death adds it."""
    f = scenario.formation
    n = scenario.n_robots
    edges = {(min(i, j), max(i, j)) for i, j in f.edge_list()}
    alive = set(range(n))
    added: list[tuple[int, int, int]] = []
    for fail in sorted(scenario.comms.failures, key=lambda x: (x.at, x.robot)):
        d = int(fail.robot)
        former = sorted({j for e in edges if d in e for j in e if j != d} & (alive - {d}))
        alive.discard(d)
        edges = {e for e in edges if d not in e}
        if _connected(n, alive, edges):
            continue
        for a, b in itertools.pairwise(former):
            if (a, b) not in edges:
                edges.add((a, b))
                added.append((a, b, d))
    return added


@dataclass(frozen=True)
class LinkPlan:
    """The compiled ``comms`` section (see the module docstring).

    Attributes:
        params: (C_SIZE,) the channel's parameter vector.
        fail_step: (N,) the step from which each robot is dead (``NEVER``: it never fails).
        edge_tag: (N, K) for every neighbour slot, −1 for an edge of the scenario's graph, else the
            robot whose death adds it (``rewire_edges``).
        score_from: (N, K) the step from which the scorer counts the slot (0, or the tagged robot's
            failure step).
    """

    params: np.ndarray
    fail_step: np.ndarray
    edge_tag: np.ndarray
    score_from: np.ndarray

    @property
    def enabled(self) -> bool:
        return bool(self.params[C.C_ON] > 0.5)


def link_plan(scenario: Scenario, nbr: np.ndarray, nbr_cnt: np.ndarray) -> LinkPlan:
    """The :class:`LinkPlan` of a scenario over its (augmented) neighbour table ``nbr`` (N, K)."""
    n = scenario.n_robots
    dt = float(scenario.sim.dt)
    fail_step = np.full(n, NEVER, dtype=np.int64)
    for f in scenario.comms.failures:
        fail_step[f.robot] = math.ceil(float(f.at) / dt - 1e-9)
    tag = -np.ones(nbr.shape, dtype=np.int64)
    for a, b, d in rewire_edges(scenario):
        for i, j in ((a, b), (b, a)):
            k = int(np.nonzero(nbr[i, : nbr_cnt[i]] == j)[0][0])
            tag[i, k] = d
    score_from = np.where(tag >= 0, fail_step[np.maximum(tag, 0)], 0).astype(np.int64)
    return LinkPlan(comms_params(scenario), fail_step, tag, score_from)


def episode_summary(plan: LinkPlan, stats: np.ndarray) -> dict[str, object]:
    """The run summary's comms keys of one episode (none with comms off); ``robots_failed`` is the
    engine's (:func:`failed_by`).

    Args:
        plan: the run's :class:`LinkPlan`; stats: (STATS_SIZE + TEAM_SIZE,) the episode's link
            counters then its team record (``comms.channel``, ``comms.team``).
    """
    from omniform.comms import team as T  # noqa: N812

    if not plan.enabled:
        return {}
    sent, lost, runs, stale = (float(x) for x in stats[: C.STATS_SIZE])
    rec = stats[C.STATS_SIZE :]
    rewired = float(rec[T.T_REWIRED_AT])
    return {
        "messages_sent": int(sent),
        "messages_lost": int(lost),
        "message_loss_rate": lost / sent if sent else None,
        "mean_loss_burst": lost / runs if runs else None,
        "stale_link_steps": int(stale),
        "robots_declared_dead": int(rec[T.T_DECLARED]),
        "rewired_at": rewired if rewired >= 0 else None,
    }


def failed_by(plan: LinkPlan, end_time: float, dt: float) -> list[int]:
    """The robots dead by ``end_time`` (s) of an episode stepped at ``dt`` (s)."""
    return [int(i) for i in np.nonzero(plan.fail_step * dt <= end_time + 1e-9)[0]]

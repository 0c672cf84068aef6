"""A controller given only as a per-robot law, run for every robot of every episode of a batch.

``register("controller", name, robot=factory)`` is all a new controller needs: its law
(``core.parts.RobotLaw``, built as ``factory(scenario, i)``) runs in the ROS 2 agent as it is, and in
the batch engines through :class:`PerRobotController`, which keeps one law object per (episode,
robot) and hands each its own :class:`~omniform.core.types.RobotObservation` every step — the
neighbours' broadcasts (ζ, centroid estimates, DWA velocities) of the same step, as the compiled
batch parts do. It runs in Python, robot by robot: fine for trying a law, slower than a compiled
batch part by two to three orders of magnitude.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from omniform.core.parts import RobotLaw
from omniform.core.types import ST_UNREACHABLE, Observation, Odometry, RobotObservation, Setup


class PerRobotController:
    """The batch part (``core.parts.Controller``) of a per-robot law ``factory(scenario, i)``."""

    def __init__(self, setup: Setup, factory: Callable[..., RobotLaw]):
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        self.compiled = c
        self.scenario = setup.scenario
        self.laws = [[factory(setup.scenario, i) for i in range(n)] for _ in range(b)]
        # each law's neighbour order → the batch's neighbour slots of that robot
        self.slots: list[list[int]] = []
        for i, law in enumerate(self.laws[0] if b else []):
            row = [int(j) for j in c.nbr[i, : c.nbr_cnt[i]]]
            if sorted(law.neighbours) != sorted(row):
                raise ValueError(f"robot {i}'s law has neighbours {law.neighbours}, the graph {tuple(row)}")
            self.slots.append([row.index(j) for j in law.neighbours])
        self.zeta = np.zeros((b, n, 2))
        self.ref_s = np.zeros((b, n))
        self.abort = np.zeros(b, dtype=np.int64)
        self.u = np.zeros((b, n, 2))
        self.omega = np.zeros((b, n))
        self.dt = float(setup.scenario.sim.dt)

    def _observation(self, b: int, i: int, odom: Odometry, obs: Observation, centroid: np.ndarray) -> Any:
        law = self.laws[b][i]
        k = self.slots[i]
        others = list(law.neighbours)
        zeta = np.array([self.laws[b][j].zeta for j in others]).reshape(-1, 2)
        est = np.array([self.laws[b][j].estimate for j in others]).reshape(-1, 2)
        v_dwa = [self.laws[b][j].v_dwa for j in others]
        return RobotObservation(
            position=np.asarray(odom.position[b, i], dtype=np.float64),
            rel=obs.rel[b, i, k].reshape(-1, 2),
            rel_valid=obs.rel_valid[b, i, k],
            away=obs.away[b, i, : obs.away_count[b, i]],
            robots=obs.robots[b, i, : obs.robots_count[b, i]],
            zeta_nbr=zeta,
            estimate_nbr=est,
            centroid=np.asarray(centroid[b], dtype=np.float64),
            v_dwa_nbr=None if any(v is None for v in v_dwa) else np.array(v_dwa).reshape(-1, 2),
        )

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        for b in map(int, np.flatnonzero(active)):
            # every robot's observation first: the broadcasts it holds are of this same step
            views = [self._observation(b, i, odom, obs, centroid) for i in range(len(self.laws[b]))]
            for i, law in enumerate(self.laws[b]):
                self.u[b, i] = law.step(views[i], self.dt)
                self.zeta[b, i] = law.zeta
                self.ref_s[b, i] = law.ref_s
            if any(law.unreachable for law in self.laws[b]):
                self.abort[b] = ST_UNREACHABLE
        return self.u, self.omega

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}

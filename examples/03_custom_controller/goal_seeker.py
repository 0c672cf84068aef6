"""A controller written outside omniform's sources, registered from a scenario's ``plugins:``.

``goal-seeker``: each robot steers to its own slot of the formation at the goal, keeps the shape
with the formation term and is pushed off the obstacle points it senses. Local information only: its
odometry, its neighbours' relative positions and the obstacle points it sees (SPEC §1). This file
is the whole controller: the law (a class with the ``omniform.core.parts.RobotLaw`` attributes) and
its registration. The batch engines run it robot by robot; the ROS 2 agent runs it as it is.
"""

from __future__ import annotations

import numpy as np

import omniform


class GoalSeeker:
    """u_i = c_f Σ_j ((p_j − p_i) − (p*_j − p*_i)) + k (slot_i − p_i) + Σ_k c_rep (p_i − q_k)/d_k³."""

    v_dwa = None
    unreachable = False

    def __init__(self, scenario, robot, **_):
        f = scenario.formation
        desired = f.position_array()
        edges = zip(f.edge_array(), f.weight_array(), strict=True)
        pairs = [(int(b if a == robot else a), float(w)) for (a, b), w in edges if robot in (a, b)]
        self.robot = robot
        self.neighbours = tuple(j for j, _ in pairs)
        self.weights = np.array([w for _, w in pairs])
        self.desired_rel = desired[list(self.neighbours)] - desired[robot]
        self.slot = np.asarray(scenario.goal.final_goal) + desired[robot] - desired.mean(axis=0)
        self.c_f = float(scenario.controller.gains.c_f)
        self.k_goal = 0.5
        self.c_rep = 0.02
        self.max_speed = float(scenario.actuator.max_speed)
        self.reset()

    def reset(self):
        self.zeta = np.zeros(2)
        self.estimate = np.zeros(2)
        self.ref_s = 0.0
        self._at_goal = False

    @property
    def reference(self):
        return self.slot

    @property
    def goal_reached_reference(self):
        return True

    def step(self, obs, dt=None):
        p = np.asarray(obs.position)
        seen = np.ones(len(self.neighbours), bool) if obs.rel_valid is None else np.asarray(obs.rel_valid)
        w = np.where(seen, self.weights, 0.0)[:, None]
        u = self.c_f * np.sum(w * (np.asarray(obs.rel) - self.desired_rel), axis=0)
        u += self.k_goal * (self.slot - p)
        for v in np.asarray(obs.away).reshape(-1, 2):
            d = max(float(np.hypot(*v)), 0.05)
            if d < 1.0:
                u += self.c_rep * v / d**3
        self.estimate = p  # no centroid estimator: this law steers to its own slot
        speed = float(np.hypot(*u))
        return u if speed <= self.max_speed else u * (self.max_speed / speed)


omniform.register("controller", "goal-seeker", robot=GoalSeeker, doc="example: steer to the formation slot")

"""The DWA law's parameter vector: every number the compiled step reads, by the index constants below.

Two blocks. The decision's (:mod:`.window`, :mod:`.rollout`: the dynamic window, the rollouts, eq.
3.12 and the cost weights) and the per-robot step's own (:mod:`.step`: the path look-ahead, the
costmap, the obstacle memory's prediction, the formation size). What the DWA shares with the
reactive law (body radius, robot–robot push, actuator speed, goal tolerance) the step reads from
the reactive law's vector (:mod:`omniform.control.params`), so each value is decided in one place.
"""

from __future__ import annotations

import numpy as np

from omniform.config import Scenario
from omniform.planning.scenario import footprint_radius

(
    V_MAX,
    A_MAX,
    W_MAX,
    ALPHA_MAX,
    PERIOD,
    HORIZON,
    DT,
    FOOTPRINT,
    CLEAR_MAX,
    DECAY,
    FORWARD,
    PATH_SCALE,
    N_VX,
    N_VY,
    N_W,
    HAS_PATH,
    W_SIGMA,
    W_HEADING,
    W_CLEARANCE,
    W_VELOCITY,
    W_OSCILLATION,
    W_OBSTACLE,
    W_GOAL_FRONT,
    W_ALIGNMENT,
    W_PATH,
    W_GOAL,
    W_AGREEMENT,
    # the per-robot step's
    LOOKAHEAD,
    RESOLUTION,
    LINES,
    PREDICTION,
    N_ROBOTS,
    N_DWA_PARAMS,
) = range(33)


def dwa_params(scenario: Scenario, has_path: bool) -> np.ndarray:
    """(N_DWA_PARAMS,) the DWA parameter vector of a validated scenario.

    Args:
        scenario: its ``controller.dwa`` section, actuator limits and formation.
        has_path: the reference is a planned path (``planning.enabled``): the path terms count.
    """
    d = scenario.controller.dwa
    a = scenario.actuator
    w = d.weights
    p = np.zeros(N_DWA_PARAMS)
    p[V_MAX] = float(d.max_speed if d.max_speed is not None else a.max_speed)
    p[A_MAX] = float(d.max_accel) if d.max_accel is not None else a.accel_limit  # finite: config checks
    p[W_MAX] = d.max_omega
    p[ALPHA_MAX] = d.max_alpha
    p[PERIOD] = d.period
    p[HORIZON] = d.horizon
    p[DT] = d.dt
    p[FOOTPRINT] = footprint_radius(scenario)
    p[CLEAR_MAX] = d.clearance_max
    p[DECAY] = d.obstacle_decay
    p[FORWARD] = d.forward_point
    p[PATH_SCALE] = d.path_scale
    p[N_VX], p[N_VY], p[N_W] = d.samples
    p[HAS_PATH] = float(has_path)
    p[W_SIGMA] = w.sigma
    p[W_HEADING] = w.heading
    p[W_CLEARANCE] = w.clearance
    p[W_VELOCITY] = w.velocity
    p[W_OSCILLATION] = w.oscillation
    p[W_OBSTACLE] = w.obstacle
    p[W_GOAL_FRONT] = w.goal_front
    p[W_ALIGNMENT] = w.alignment
    p[W_PATH] = w.path
    p[W_GOAL] = w.goal
    p[W_AGREEMENT] = w.agreement
    p[LOOKAHEAD] = d.lookahead
    p[RESOLUTION] = d.costmap_resolution
    p[LINES] = float(d.obstacle_model == "lines")
    p[PREDICTION] = d.obstacle_prediction
    p[N_ROBOTS] = scenario.n_robots
    return p

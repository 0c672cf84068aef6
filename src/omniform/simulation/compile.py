"""A scenario turned into the arrays every engine reads (:class:`omniform.core.types.Compiled`)."""

from __future__ import annotations

import math

import numpy as np

from omniform.comms.plan import link_plan, rewire_edges
from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.gains import formation_gains
from omniform.control.params import build_params
from omniform.control.reference import cumulative_length
from omniform.control.safety.params import build_safety_params
from omniform.core.types import Compiled
from omniform.formation.graph import neighbour_table
from omniform.planning.engage import planning_engaged, resolve_planning
from omniform.simulation.payload import payload_tables
from omniform.simulation.scoring import goal_waypoints
from omniform.world.world import World


def reference_path(scenario: Scenario, start_centroid: np.ndarray, world: World | None = None) -> np.ndarray:
    """(W, 2) the centroid reference: the goal point, or the waypoints in order; for the reactive
    controller when the planner engages (``planning.engage.planning_engaged``, and a ``world``), the
    planned path from the start centroid (``planning.squeeze.reactive_reference``: (W, 4) with the
    formation's scale and rotation when it squeezes through an opening; raises
    ``UnreachableGoalError`` when there is no path)."""
    g = scenario.goal
    if world is not None and scenario.controller.type == "reactive" and planning_engaged(scenario, world):
        from omniform.planning.squeeze import reactive_reference

        return reactive_reference(scenario, world, start_centroid)
    if g.waypoints is not None:
        return np.asarray(g.waypoints, dtype=np.float64).reshape(-1, 2)
    return np.asarray(g.position, dtype=np.float64).reshape(1, 2)


def planned_reference_path(scenario: Scenario) -> np.ndarray | None:
    """(P, 2) the planned centroid reference the simulators give the reactive law when the planner
    engages (``planning.enabled`` true, or ``auto`` with the straight line blocked: from the nominal
    start centroid, on the static obstacles, :func:`reference_path`); None when it does not or for
    another controller. The ROS 2 agents follow it too: the map is every robot's configuration."""
    s, _ = resolve_planning(scenario)
    if s.controller.type != "reactive":
        return None
    world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
    if not planning_engaged(s, world):
        return None
    return reference_path(s, np.asarray(s.robots.start, dtype=np.float64).mean(axis=0), world)


def compile_scenario(scenario: Scenario, takeover: float | None = None) -> Compiled:
    """Arrays for :func:`omniform.simulation.kernel.simulate_batch` from a validated scenario (its
    ``planning.enabled: auto`` resolved first, ``planning.engage``); with ``takeover`` (s, from
    ``planning.takeover.takeover_after``) the planner takes over a stalled team after that long
    (``planning.takeover``; not armed when no path could ever be planned)."""
    s, _ = resolve_planning(scenario)
    f = s.formation
    start = np.asarray(s.robots.start, dtype=np.float64)
    desired = np.asarray(f.positions, dtype=np.float64)
    n = start.shape[0]
    # the edges a failure may add (comms.plan's rewiring rule) ride along with weight 0
    extra = rewire_edges(s)
    added = np.array([(a, b) for a, b, _ in extra], dtype=int).reshape(-1, 2)
    edges = np.concatenate([f.edge_array(), added])
    weights = np.concatenate([f.weight_array(), np.zeros(len(extra))])
    nbr, nbr_w, nbr_cnt = neighbour_table(n, edges, weights)
    desired_rel = np.zeros((n, nbr.shape[1], 2))
    for i in range(n):
        for k in range(nbr_cnt[i]):
            desired_rel[i, k] = desired[nbr[i, k]] - desired[i]
    world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
    dt = float(s.sim.dt)
    n_steps = math.ceil(float(s.sim.t_max) / dt - 1e-9)
    if any(m is not None for m in world.motions):
        offsets = world.offsets(np.arange(n_steps + 1) * dt)
    else:
        # a static world needs no clock of every step: its offsets stay zero (pages never touched)
        offsets = np.zeros((n_steps + 1, world.n_obstacles, 2))
    ref = reference_path(s, start.mean(axis=0), world)
    cum = cumulative_length(ref)
    params = build_params(s)
    tables = None
    if takeover is not None and ref.shape[1] == 2:
        from omniform.planning.takeover import takeover_tables

        tables = takeover_tables(s, world)
        if tables is not None:
            params[P.TAKEOVER] = float(takeover)
    return Compiled(
        world=world,
        start=start,
        desired=desired,
        desired_rel=desired_rel,
        nbr=nbr,
        nbr_w=nbr_w,
        nbr_cnt=nbr_cnt,
        offsets=np.ascontiguousarray(offsets),
        ref_path=np.ascontiguousarray(ref),
        ref_cum=cum,
        params=params,
        c_f=formation_gains(s),
        safety=build_safety_params(s),
        n_steps=n_steps,
        log_every=int(s.sim.log_every),
        links=link_plan(s, nbr, nbr_cnt),
        goal_path=goal_waypoints(s.goal.waypoints),
        payload=payload_tables(s) if s.payload is not None else None,
        takeover=tables,
    )

"""ReactiveAgent: robot-by-robot control gives the batch engine's motion."""

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.control.reactive.agent import ReactiveAgent
from omniform.core.types import RobotObservation as AgentObservation
from omniform.models.actuator import actuate
from omniform.simulation.engine import run_batch
from omniform.world.geometry import closest_points
from omniform.world.world import World


def _drive_agents(s, steps):
    """Four independent agents, each fed only its own observation, on the kinematic plant."""
    n = len(s.robots.start)
    agents = [ReactiveAgent(s, i) for i in range(n)]
    world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
    p = np.asarray(s.robots.start, dtype=float)
    v = np.zeros_like(p)
    a = s.actuator
    out = [p.copy()]
    for _ in range(steps):
        q, _ = closest_points(world, p)  # (N, K, 2) closest boundary point of each obstacle
        u = np.zeros_like(p)
        zetas = [ag.zeta.copy() for ag in agents]
        for i, ag in enumerate(agents):
            nb = list(ag.neighbours)
            obs = AgentObservation(
                position=p[i],
                rel=p[nb] - p[i],
                away=p[i] - q[i],
                robots=p[i] - np.delete(p, i, axis=0),
                zeta_nbr=np.array([zetas[j] for j in nb]),
                velocity=v[i],  # the measured own velocity, as the kernel gives its safety filter
            )
            u[i] = ag.step(obs)
        for i in range(n):
            v[i] = actuate(u[i, 0], u[i, 1], v[i, 0], v[i, 1], s.sim.dt, a.enabled, a.deadzone, a.min_speed,
                           a.max_speed, a.accel_limit, a.s_curve_width)
        p = p + v * s.sim.dt
        out.append(p.copy())
    return np.array(out)


def test_agents_follow_the_batch_engine():
    # 10 ms steps: the agents are stepped in Python, and the thesis' 1 ms would make this 12,000 steps.
    # The fused kernel passes its safety filter only the points and teammates within
    # controller.safety.range; the agents are given everything: a range over the whole world makes
    # both see the same (a teammate entering the range has no velocity history in the kernel)
    over = ["controller.centroid=local", "sim.t_max=12", "sim.log_every=1", "sim.dt=0.01",
            "controller.safety.range=100"]
    s = load_scenario("thesis-numerical", over)
    traj = run_batch(s, log_episodes=(0,)).trajectories[0]
    mine = _drive_agents(s, len(traj.t) - 1)
    # same law, summed in another order: agreement to rounding, far below a millimetre
    np.testing.assert_allclose(mine[: len(traj.t)], traj.positions, atol=1e-6)
    assert np.linalg.norm(mine[-1] - mine[0], axis=1).min() > 3.0  # they really drove


def test_agent_rejects_bad_observations():
    s = load_scenario("thesis-numerical", ["controller.centroid=local"])
    ag = ReactiveAgent(s, 0)
    assert ag.neighbours == (1, 2)
    with pytest.raises(ValueError, match=r"rel must have shape \(2, 2\)"):
        ag.step(AgentObservation(position=np.zeros(2), rel=np.zeros((3, 2))))
    with pytest.raises(ValueError, match="NaN"):
        ag.step(AgentObservation(position=np.array([np.nan, 0.0]), rel=np.zeros((2, 2))))
    with pytest.raises(ValueError, match="dt must be"):
        ag.step(AgentObservation(position=np.zeros(2), rel=np.zeros((2, 2))), dt=0.0)
    with pytest.raises(ValueError, match="out of range"):
        ReactiveAgent(s, 4)
    coord = ReactiveAgent(load_scenario("thesis-numerical", ["controller.centroid=coordinator"]), 0)
    with pytest.raises(ValueError, match="coordinator"):
        coord.step(AgentObservation(position=np.zeros(2), rel=np.zeros((2, 2))))


def test_lost_neighbour_drops_out_of_the_formation_term():
    # the law's formation term itself: the safety filter off (it would cap 10 m/s at the limits)
    over = ["controller.centroid=local", "controller.terms.group=false", "controller.safety.enabled=false"]
    s = load_scenario("thesis-numerical", over)
    ag = ReactiveAgent(s, 0)
    # neighbour 1 is 1 m further along +y than desired, neighbour 2 exactly in place
    obs = AgentObservation(position=np.zeros(2), rel=np.array([[0.0, 4.0], [-2.0, 0.0]]))
    u = ag.step(obs)
    assert u == pytest.approx([0.0, 10.0])  # c_f · w · 1 m
    ag.reset()
    obs.rel_valid = np.array([False, True])
    assert ag.step(obs) == pytest.approx([0.0, 0.0])

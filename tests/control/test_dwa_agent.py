"""DWAAgent: robot-by-robot DWA, each robot fed only its own observation, gives the stepped engine's
motion (controller.type: dwa, ideal sensing, kinematic plant)."""

from __future__ import annotations

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.control.dwa.agent import DWAAgent
from omniform.core.types import GroundTruth, Setup
from omniform.core.types import RobotObservation as AgentObservation
from omniform.models.actuator import actuate
from omniform.simulation.compile import compile_scenario
from omniform.simulation.engine import run_batch
from omniform.simulation.near import observe_world
from omniform.simulation.starts import episode_seed


def _drive(
    s, start: np.ndarray, steps: int, known_start: bool = True, sensing: str = "ideal"
) -> tuple[np.ndarray, list[DWAAgent]]:
    """N independent agents on the kinematic plant (the stepper's actuator and Euler step).

    Each gets only its own observation: its odometry, its neighbours' relative positions, obstacle
    points p_i − q and the other robots' relative positions — with ``sensing="ideal"`` every
    obstacle's closest point (the scorer's geometry, as the stepper's ideal sensing), with
    ``"lidar"`` robot i's slice of the stepper's lidar sensing (its own scan and perception) — and
    its neighbours' broadcast DWA velocities of the previous step. ``known_start``: each agent is
    told the true start centroid (as the stepped engine uses it), else it starts its reference from
    its own centroid estimate. Returns positions (steps + 1, N, 2) and the agents.
    """
    c = compile_scenario(s)
    w = c.world
    n = len(start)
    centroid = start.mean(axis=0)
    agents = [DWAAgent(s, i, start=centroid if known_start else None) for i in range(n)]
    p = start.astype(np.float64, copy=True)
    v = np.zeros_like(p)
    a = s.actuator
    dt = float(s.sim.dt)
    k_obs = max(w.n_obstacles, 1)
    cp = np.zeros((1, n, k_obs, 3))
    pair = np.zeros((1, n, n))
    kinds = w.kinds if w.n_obstacles else np.zeros(0, dtype=np.int64)
    lidar = None
    if sensing == "lidar":
        from omniform.simulation.sensors.lidar_sensing import LidarSensing

        lidar = LidarSensing(Setup(s, c, start[None], [episode_seed(int(s.sim.seed), 0)]))
    out = [p.copy()]
    for step in range(steps):
        observe_world(p, kinds, w.circles, w.segments, w.seg_range, c.offsets[step], cp[0], pair[0])
        sent = [ag.v_dwa.copy() for ag in agents]  # what each robot broadcast after its last step
        if lidar is not None:
            truth = GroundTruth(
                step,
                step * dt,
                p[None],
                v[None],
                np.zeros((1, n)),
                cp,
                pair,
                c.offsets[step],
                np.ones(1, bool),
            )
            o = lidar.observe(truth)
        u = np.zeros_like(p)
        for i, ag in enumerate(agents):
            nb = list(ag.neighbours)
            if lidar is None:
                rel, valid = p[nb] - p[i], None
                away = p[i] - cp[0, i, : w.n_obstacles, :2]
                robots = p[i] - np.delete(p, i, axis=0)
            else:
                k = len(nb)
                rel, valid = o.rel[0, i, :k].copy(), o.rel_valid[0, i, :k].copy()
                away = o.away[0, i, : o.away_count[0, i]].copy()
                robots = o.robots[0, i, : o.robots_count[0, i]].copy()
            obs = AgentObservation(
                position=p[i].copy(),
                rel=rel,
                rel_valid=valid,
                away=away,
                robots=robots,
                v_dwa_nbr=np.array([sent[j] for j in nb]),
            )
            u[i] = ag.step(obs, dt)
        for i in range(n):
            v[i] = actuate(
                u[i, 0],
                u[i, 1],
                v[i, 0],
                v[i, 1],
                dt,
                a.enabled,
                a.deadzone,
                a.min_speed,
                a.max_speed,
                a.accel_limit,
                a.s_curve_width,
            )
            p[i, 0] += v[i, 0] * dt
            p[i, 1] += v[i, 1] * dt
        out.append(p.copy())
    return np.array(out), agents


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("exp1-square", []),  # waypoints around a square, no obstacles
        ("exp2-two-obstacles", []),  # two obstacles in the costmaps, agreement term at work
        # the planner on the scenario's map; its grid is placed from the scenario's nominal starts
        # (the batch engine places it from the episode's drawn starts), so no start noise here
        ("exp3-corridor", ["robots.start_noise_sd=0"]),
        # each robot's own scan; without the planner the batch controller merges nothing either
        ("exp2-two-obstacles", ["sensing.mode=lidar"]),
    ],
)
def test_agents_reproduce_the_stepped_engine(name: str, sets: list[str]) -> None:
    s = load_scenario(name, ["controller.type=dwa", "sim.log_every=1", *sets])
    r = run_batch(s, episodes=1, log_episodes=(0,), engine="stepper")
    assert r.results[0].success
    traj = r.trajectories[0].positions  # (T, N, 2), rows before each step's command
    mine, agents = _drive(s, traj[0], len(traj) - 1, sensing=s.sensing.mode)
    # the same compiled functions on the same inputs, summed in the same order: the same bits. A
    # looser tolerance would hide a difference in the decision inputs: DWA takes an argmin over
    # samples, so a changed input flips a choice sooner or later and the paths part by decimetres
    # (exp3 with start noise, where only the planner's grid placement differs, parts by 2.4 m).
    assert np.array_equal(mine, traj), float(np.abs(mine - traj).max())
    assert sum(ag.no_admissible > 0 for ag in agents) <= 4
    assert r.results[0].extras["dwa_decisions_without_admissible_sample"] >= max(
        a.no_admissible for a in agents
    )
    assert all(ag.decisions == (len(traj) - 2) // 10 + 1 for ag in agents)  # every 0.1 s from t = 0


def test_agents_reach_the_exp1_goal_without_collision() -> None:
    """The agents alone, each starting its reference from its own centroid estimate."""
    s = load_scenario("exp1-square", ["controller.type=dwa"])
    start = np.asarray(s.robots.start, dtype=float) + np.array(
        [[0.02, -0.03], [-0.01, 0.02], [0.03, 0.0], [0.0, 0.01]]
    )
    mine, agents = _drive(s, start, 2500, known_start=False)
    n = len(start)
    sep = min(float(np.hypot(*(mine[:, i] - mine[:, j]).T).min()) for i in range(n) for j in range(i + 1, n))
    assert sep > 2.0 * s.robots.radius  # no two bodies ever touched
    goal = np.asarray(s.goal.points[-1])
    dist = np.hypot(*(mine.mean(axis=1) - goal).T)
    # the waypoints end where they start: the centroid went out along the square and came back
    # (without the planner DWA cuts the square's far corner, as the stepped engine does: its
    # centroid gets 1.95-2.73 m from the start in seeds 0-5)
    far = int(dist.argmax())
    assert dist[far] > 1.5
    back = far + np.nonzero(dist[far:] <= s.goal.tolerance)[0]
    assert len(back) and back[0] * s.sim.dt < 25.0
    assert dist[back[0] :].max() <= s.goal.tolerance  # and stayed
    desired = np.asarray(s.formation.positions)
    ef = [
        np.hypot(*((mine[-1, j] - mine[-1, i]) - (desired[j] - desired[i])))
        for i, j in s.formation.edge_array()
    ]
    assert max(ef) <= s.success.formation_tolerance
    assert all(ag.goal_reached_reference and not ag.unreachable for ag in agents)


def test_decisions_follow_the_period_and_hold_between() -> None:
    s = load_scenario("exp2-two-obstacles", ["controller.type=dwa"])
    ag = DWAAgent(s, 0)
    k = len(ag.neighbours)
    obs = AgentObservation(position=np.asarray(s.robots.start[0], dtype=float), rel=np.zeros((k, 2)))
    obs.rel = np.asarray(s.robots.start, dtype=float)[list(ag.neighbours)] - obs.position
    seen = []
    for _ in range(10):
        ag.step(obs, 0.03)  # period 0.1 s: the nearest step is every third
        seen.append(ag.decisions)
    assert seen == [1, 1, 1, 2, 2, 2, 3, 3, 3, 4]
    held = ag.v_dwa.copy()
    ag.step(obs, 0.03)
    assert np.array_equal(ag.v_dwa, held)
    ag.reset()
    assert ag.decisions == 0 and np.array_equal(ag.v_dwa, np.zeros(2)) and len(ag.path) == 0
    ag.step(obs)
    assert ag.decisions == 1 and len(ag.path) >= 2


def test_agent_rejects_bad_observations() -> None:
    s = load_scenario("exp2-two-obstacles", ["controller.type=dwa"])
    ag = DWAAgent(s, 0)
    k = len(ag.neighbours)
    good = {"position": np.zeros(2), "rel": np.ones((k, 2))}
    cases = [
        ({"rel": np.zeros((k + 1, 2))}, rf"rel must have shape \({k}, 2\)"),
        ({"position": np.array([np.nan, 0.0])}, "position contains NaN"),
        ({"position": np.zeros(3)}, r"position must have shape \(2,\)"),
        ({"rel_valid": np.ones(k + 1, dtype=bool)}, r"rel_valid must have shape"),
        ({"v_dwa_nbr": np.zeros((1, 3))}, r"v_dwa_nbr must have shape"),
        ({"v_dwa_nbr": np.full((k, 2), np.inf)}, "v_dwa_nbr contains NaN or inf"),
        ({"away": np.array([[1.0, np.nan]])}, "away contains NaN"),
        ({"robots": np.array([[np.inf, 0.0]])}, "robots contains NaN"),
    ]
    for change, msg in cases:
        with pytest.raises(ValueError, match=msg):
            ag.step(AgentObservation(**{**good, **change}))
    with pytest.raises(ValueError, match="dt must be"):
        ag.step(AgentObservation(**good), dt=0.0)
    assert ag.decisions == 0  # a rejected observation changed nothing
    with pytest.raises(ValueError, match="out of range"):
        DWAAgent(s, 4)
    with pytest.raises(ValueError, match=r"controller\.type: dwa"):
        DWAAgent(load_scenario("exp2-two-obstacles"), 0)
    with pytest.raises(ValueError, match=r"start must have shape \(2,\)"):
        DWAAgent(s, 0, start=np.zeros(3))

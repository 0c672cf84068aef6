"""The batch engine: a scenario's episodes run together in the fused kernel.

Everything that is the same for all episodes (world, graph, obstacle motion, parameters) is
compiled into arrays once; each episode gets its own seed and start. The batch is cut into chunks
so a progress bar can report on long runs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from omniform.config import Scenario
from omniform.control.params import build_params
from omniform.formation.graph import neighbour_table
from omniform.models.mecanum import wheel_speeds
from omniform.simulation import kernel as K  # noqa: N812
from omniform.simulation.starts import draw_starts, episode_seed
from omniform.simulation.trajectory import Trajectory
from omniform.world.world import World


@dataclass
class EpisodeResult:
    """Outcome and metrics of one episode (SPEC §4–5)."""

    episode: int
    seed: int
    success: bool
    failure: str | None
    time_to_goal: float | None
    min_obstacle_clearance: float | None
    min_robot_separation: float
    formation_rmse: float
    max_formation_error: float
    final_formation_error: float
    distance_rmse_to_robot0: list[float]
    distance_sd_to_robot0: list[float]
    path_length: list[float]
    end_time: float
    failure_position: list[float] | None
    start_redraws: int


@dataclass
class BatchResult:
    """All episodes of one run."""

    scenario: str
    controller: str
    results: list[EpisodeResult]
    wall_time_s: float
    trajectories: dict[int, Trajectory] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return sum(r.success for r in self.results) / max(len(self.results), 1)


@dataclass(frozen=True)
class Compiled:
    """A scenario turned into the kernel's arrays."""

    world: World
    start: np.ndarray
    desired: np.ndarray
    desired_rel: np.ndarray
    nbr: np.ndarray
    nbr_w: np.ndarray
    nbr_cnt: np.ndarray
    offsets: np.ndarray
    ref_path: np.ndarray
    ref_cum: np.ndarray
    params: np.ndarray
    n_steps: int
    log_every: int


def reference_path(scenario: Scenario, start_centroid: np.ndarray) -> np.ndarray:
    """(W, 2) the centroid reference: the goal point, or the waypoints in order."""
    g = scenario.goal
    if g.waypoints is not None:
        return np.asarray(g.waypoints, dtype=np.float64).reshape(-1, 2)
    return np.asarray(g.position, dtype=np.float64).reshape(1, 2)


def compile_scenario(scenario: Scenario) -> Compiled:
    """Arrays for :func:`omniform.simulation.kernel.simulate_batch` from a validated scenario."""
    s = scenario
    f = s.formation
    start = np.asarray(s.robots.start, dtype=np.float64)
    desired = np.asarray(f.positions, dtype=np.float64)
    n = start.shape[0]
    nbr, nbr_w, nbr_cnt = neighbour_table(n, f.edge_array(), f.weight_array())
    desired_rel = np.zeros((n, nbr.shape[1], 2))
    for i in range(n):
        for k in range(nbr_cnt[i]):
            desired_rel[i, k] = desired[nbr[i, k]] - desired[i]
    world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
    dt = float(s.sim.dt)
    n_steps = math.ceil(float(s.sim.t_max) / dt - 1e-9)
    offsets = world.offsets(np.arange(n_steps + 1) * dt)
    ref = reference_path(s, start.mean(axis=0))
    cum = (
        np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref, axis=0).T))]) if len(ref) > 1 else np.zeros(1)
    )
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
        params=build_params(s),
        n_steps=n_steps,
        log_every=int(s.sim.log_every),
    )


def _episode_result(
    b: int,
    seed: int,
    m: np.ndarray,
    path_len: np.ndarray,
    dist_err: np.ndarray,
    redraws: int,
    has_obstacles: bool,
) -> EpisodeResult:
    status = int(m[K.M_STATUS])
    samples = max(m[K.M_SAMPLES], 1.0)
    mean_err = dist_err[1:, 0] / samples
    rmse = np.sqrt(dist_err[1:, 1] / samples)
    sd = np.sqrt(np.maximum(dist_err[1:, 1] / samples - mean_err**2, 0.0))
    success = status == K.ST_SUCCESS
    return EpisodeResult(
        episode=b,
        seed=seed,
        success=success,
        failure=K.STATUS_NAMES[status],
        time_to_goal=float(m[K.M_TIME_TO_GOAL]) if success else None,
        min_obstacle_clearance=float(m[K.M_MIN_CLEARANCE]) if has_obstacles else None,
        min_robot_separation=float(m[K.M_MIN_SEPARATION]),
        formation_rmse=float(math.sqrt(m[K.M_EF_SUMSQ] / samples)),
        max_formation_error=float(m[K.M_EF_MAX]),
        final_formation_error=float(m[K.M_EF_FINAL]),
        distance_rmse_to_robot0=[float(x) for x in rmse],
        distance_sd_to_robot0=[float(x) for x in sd],
        path_length=[float(x) for x in path_len],
        end_time=float(m[K.M_END_TIME]),
        failure_position=None if success else [float(m[K.M_EVENT_X]), float(m[K.M_EVENT_Y])],
        start_redraws=redraws,
    )


def run_batch(
    scenario: Scenario,
    episodes: int | None = None,
    seed: int | None = None,
    log_episodes: Sequence[int] = (0,),
    chunk: int = 512,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Run a scenario's episodes.

    Args:
        scenario: a validated :class:`omniform.config.Scenario`.
        episodes: number of episodes B (default ``sim.episodes``).
        seed: base seed S (default ``sim.seed``); episode b uses seed S + b.
        log_episodes: episode indices whose trajectories are logged.
        chunk: episodes per kernel call (the progress granularity).
        progress: called with the number of episodes finished after each chunk.

    Returns:
        A :class:`BatchResult` with one :class:`EpisodeResult` per episode.
    """
    s = scenario
    if s.controller.type != "reactive":
        raise ValueError(
            f"controller.type {s.controller.type!r} is not available in this version; use 'reactive'"
        )
    if s.sensing.mode != "ideal":
        raise ValueError(
            f"sensing.mode {s.sensing.mode!r} is not available in the batch engine yet; use 'ideal'"
        )
    b_total = int(episodes if episodes is not None else s.sim.episodes)
    if b_total < 1:
        raise ValueError("the number of episodes must be at least 1")
    base = int(seed if seed is not None else s.sim.seed)
    c = compile_scenario(s)
    t0 = time.perf_counter()
    n = c.start.shape[0]
    seeds = [episode_seed(base, b) for b in range(b_total)]
    starts, redraws = draw_starts(
        c.start,
        float(s.robots.start_noise_sd),
        float(s.robots.radius),
        c.world,
        c.offsets[0],
        seeds,
        int(s.robots.max_start_redraws),
    )
    logged = sorted({e for e in log_episodes if 0 <= e < b_total})
    n_rows = c.n_steps // c.log_every + 1
    log = np.zeros((max(len(logged), 1), n_rows, n, K.LOG_FIELDS))
    log_zeta = np.zeros((max(len(logged), 1), n_rows, n, 2))
    log_ref = np.zeros((max(len(logged), 1), n_rows, 2))
    slot = -np.ones(b_total, dtype=np.int64)
    for k, e in enumerate(logged):
        slot[e] = k
    metrics = np.zeros((b_total, K.N_METRICS))
    path_len = np.zeros((b_total, n))
    dist_err = np.zeros((b_total, n, 2))
    w = c.world
    for lo in range(0, b_total, chunk):
        hi = min(b_total, lo + chunk)
        K.simulate_batch(
            starts[lo:hi],
            c.desired,
            c.desired_rel,
            c.nbr,
            c.nbr_w,
            c.nbr_cnt,
            w.kinds,
            w.circles,
            w.segments,
            w.seg_range,
            c.offsets,
            c.ref_path,
            c.ref_cum,
            c.params,
            c.n_steps,
            c.log_every,
            slot[lo:hi],
            metrics[lo:hi],
            path_len[lo:hi],
            dist_err[lo:hi],
            log,
            log_zeta,
            log_ref,
        )
        if progress is not None:
            progress(hi - lo)
    wall = time.perf_counter() - t0
    results = [
        _episode_result(b, seeds[b], metrics[b], path_len[b], dist_err[b], int(redraws[b]), w.n_obstacles > 0)
        for b in range(b_total)
    ]
    trajectories = {}
    dt = float(c.params[K.P.DT])
    for k, e in enumerate(logged):
        end_step = round(metrics[e, K.M_END_TIME] / dt)
        rows = max(1, -(-end_step // c.log_every))
        steps = np.arange(rows) * c.log_every
        vel = log[k, :rows, :, 2:4]
        trajectories[e] = Trajectory(
            t=steps * dt,
            positions=log[k, :rows, :, 0:2].copy(),
            velocities=vel.copy(),
            commands=log[k, :rows, :, 4:6].copy(),
            zeta=log_zeta[k, :rows].copy(),
            wheel_speeds=wheel_speeds(vel, 0.0, float(s.robot.wheel_base), float(s.robot.wheel_radius)),
            centroid_reference=log_ref[k, :rows].copy(),
            obstacle_offsets=c.offsets[steps].copy(),
            formation_error=formation_error(log[k, :rows, :, 0:2], c.desired, s.formation.edge_array()),
            episode=e,
            seed=seeds[e],
        )
    return BatchResult(
        scenario=str(s.name),
        controller=str(s.controller.type),
        results=results,
        wall_time_s=wall,
        trajectories=trajectories,
    )


def formation_error(positions: np.ndarray, desired: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """e_f = sqrt(mean over edges ‖(p_j − p_i) − (p*_j − p*_i)‖²) (SPEC §5).

    Args:
        positions: (..., N, 2) robot positions.
        desired: (N, 2) desired positions.
        edges: (E, 2) graph edges.

    Returns:
        (...) formation error in m.
    """
    e = np.asarray(edges, dtype=int)
    p = np.asarray(positions, dtype=np.float64)
    dev = (p[..., e[:, 1], :] - p[..., e[:, 0], :]) - (desired[e[:, 1]] - desired[e[:, 0]])
    return np.sqrt(np.mean(np.sum(dev**2, axis=-1), axis=-1))

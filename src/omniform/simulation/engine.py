"""The batch engine: a scenario's episodes run together.

Everything that is the same for all episodes (world, graph, obstacle motion, parameters) is
compiled into arrays once (:mod:`omniform.simulation.compile`); each episode gets its own seed and
start. Ideal sensing with the reactive controller on the 2D plant runs in the fused kernel (cut
into chunks so a progress bar can report on long runs); every other combination of sensing,
controller and backend runs in the stepped engine (:mod:`omniform.simulation.stepper`).
"""

from __future__ import annotations

import gc
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from typing import Any

import numba
import numpy as np

from omniform.comms.plan import episode_summary, failed_by
from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.gains import gains_used
from omniform.control.reactive.batch import desired_offsets
from omniform.control.safety import guard as G  # noqa: N812
from omniform.core.registry import names
from omniform.core.types import ST_SUCCESS, ST_UNREACHABLE, STATUS_NAMES
from omniform.models.mecanum import wheel_speeds
from omniform.planning import takeover as TK  # noqa: N812
from omniform.planning.engage import resolve_planning
from omniform.simulation import kernel as K  # noqa: N812
from omniform.simulation import lean as L  # noqa: N812
from omniform.simulation import payload as PL  # noqa: N812
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.budget import check_run
from omniform.simulation.compile import Compiled, compile_scenario, reference_path
from omniform.simulation.starts import draw_starts, episode_seed
from omniform.simulation.trajectory import Trajectory, formation_error

__all__ = [
    "BatchResult",
    "Compiled",
    "EpisodeResult",
    "compile_scenario",
    "engine_for",
    "formation_error",
    "reference_path",
    "run_batch",
]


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
    extras: dict[str, Any] = field(default_factory=dict)
    #: goals with waypoints: the largest distance (m) of the centroid from the goal polyline (start
    #: centroid → waypoints) over the run, and the intermediate waypoints it never came within
    #: ``control.params.waypoint_radius`` of; None for a point goal
    max_path_deviation: float | None = None
    waypoints_missed: int | None = None

    @property
    def failure_time(self) -> float | None:
        """Time in s at which the episode ended without success (the failure was detected), else None."""
        return None if self.success else self.end_time


_RESULT_FIELDS = tuple(f.name for f in fields(EpisodeResult))


@dataclass
class BatchResult:
    """All episodes of one run."""

    scenario: str
    controller: str
    results: list[EpisodeResult]
    wall_time_s: float
    trajectories: dict[int, Trajectory] = field(default_factory=dict)
    #: the gains the robots used (``control.gains.gains_used``): c_f per robot after the bound
    gains: dict[str, Any] = field(default_factory=dict)
    #: whether the global planner engaged, and why (``planning.engage.PlanningDecision.summary``)
    planning: dict[str, Any] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return sum(r.success for r in self.results) / max(len(self.results), 1)


def _episode_result(
    b: int, seed: int, m: np.ndarray, path_len: np.ndarray, dist_err: np.ndarray, redraws: int,
    has_obstacles: bool, extras: dict[str, Any] | None = None, n_waypoints: int = 0,
    waypoint_radius: float = 0.0,
) -> EpisodeResult:
    """One episode's :class:`EpisodeResult` from its scores m, path lengths (N,) and distance
    errors (N, 2) (:func:`_episode_results` for a batch of one)."""
    return _episode_results(
        [seed], m[None], path_len[None], dist_err[None], [redraws], has_obstacles, [extras], n_waypoints,
        waypoint_radius, first=b,
    )[0]


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block (restored as it was)."""
    collecting = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if collecting:
            gc.enable()


def _episode_results(
    seeds: Sequence[int],
    m: np.ndarray,
    path_len: np.ndarray,
    dist_err: np.ndarray,
    redraws: Sequence[int] | np.ndarray,
    has_obstacles: bool,
    extras: Sequence[dict[str, Any] | None],
    n_waypoints: int = 0,
    waypoint_radius: float = 0.0,
    first: int = 0,
) -> list[EpisodeResult]:
    """The :class:`EpisodeResult` of every episode of a batch, numbered from ``first``.

    Args:
        seeds, redraws, extras: per episode (B,).
        m: (B, score size) the scorer's rows; path_len: (B, N) m; dist_err: (B, N, 2) the sums of the
            distance errors to robot 0 and of their squares.
        has_obstacles: the world has obstacles (else no clearance is reported).
        n_waypoints, waypoint_radius: the goal's waypoints and their radius (m), 0 for a point goal.

    The metrics are computed for the whole batch at once (a run of 10,000 episodes spent a
    quarter of its time here one episode at a time), with the same operations per element.
    """
    # tens of thousands of small objects in one go: the cyclic collector would otherwise walk every
    # object of the process several times over while they are made
    with _collector_paused():
        status = m[:, S.M_STATUS].astype(np.int64).tolist()
        samples = np.maximum(m[:, S.M_SAMPLES], 1.0)
        mean_err = dist_err[:, 1:, 0] / samples[:, None]
        rmse = np.sqrt(dist_err[:, 1:, 1] / samples[:, None]).tolist()
        sd = np.sqrt(np.maximum(dist_err[:, 1:, 1] / samples[:, None] - mean_err**2, 0.0)).tolist()
        ef_rmse = np.sqrt(m[:, S.M_EF_SUMSQ] / samples).tolist()
        cols = (S.M_TIME_TO_GOAL, S.M_MIN_CLEARANCE, S.M_MIN_SEPARATION, S.M_EF_MAX, S.M_EF_FINAL,
                S.M_END_TIME, S.M_EVENT_X, S.M_EVENT_Y)  # fmt: skip
        t_goal, clear, sep, ef_max, ef_final, end, ex, ey = (m[:, k].tolist() for k in cols)
        paths = path_len.tolist()
        dev: list[float | None] = [None] * len(status)
        missed: list[int | None] = [None] * len(status)
        if n_waypoints:
            dev = np.sqrt(m[:, S.M_PATH_DEV_SQ]).tolist()
            missed = [S.waypoints_missed(row, n_waypoints, waypoint_radius) for row in m]
        ok = [code == ST_SUCCESS for code in status]
        b = len(status)
        columns = {  # one list per field; the objects are made from them positionally, in field order
            "episode": range(first, first + b),
            "seed": seeds,
            "success": ok,
            "failure": [STATUS_NAMES[code] for code in status],
            "time_to_goal": [t if s else None for t, s in zip(t_goal, ok, strict=True)],
            "min_obstacle_clearance": clear if has_obstacles else [None] * b,
            "min_robot_separation": sep,
            "formation_rmse": ef_rmse,
            "max_formation_error": ef_max,
            "final_formation_error": ef_final,
            "distance_rmse_to_robot0": rmse,
            "distance_sd_to_robot0": sd,
            "path_length": paths,
            "end_time": end,
            "failure_position": [None if s else [x, y] for s, x, y in zip(ok, ex, ey, strict=True)],
            "start_redraws": [int(r) for r in redraws],
            "extras": [dict(e or {}) for e in extras],
            "max_path_deviation": dev,
            "waypoints_missed": missed,
        }
        return [EpisodeResult(*row) for row in zip(*(columns[f] for f in _RESULT_FIELDS), strict=True)]


def _unreachable_result(
    b: int, seed: int, start: np.ndarray, c: Compiled, s: Scenario, redraws: int
) -> EpisodeResult:
    """An episode that never started because the planner found no path (scored at its start)."""
    n = start.shape[0]
    pairs = [float(np.hypot(*(start[i] - start[j]))) for i in range(n) for j in range(i + 1, n)]
    sep = min(pairs, default=float("inf"))
    ef = float(formation_error(start[None], c.desired, s.formation.edge_array())[0])
    d0 = np.hypot(*(start[1:] - start[0]).T) - np.hypot(*(c.desired[1:] - c.desired[0]).T)
    wp = c.goal_path
    missed = None
    if len(wp):
        # it never left its start: every intermediate waypoint farther than the radius is missed
        far = np.hypot(*(wp[:-1] - start.mean(axis=0)).T) > float(c.params[P.WAYPOINT_RADIUS])
        missed = int(np.sum(far))
    return EpisodeResult(
        episode=b,
        seed=seed,
        success=False,
        failure=STATUS_NAMES[ST_UNREACHABLE],
        time_to_goal=None,
        min_obstacle_clearance=None,
        min_robot_separation=sep,
        formation_rmse=ef,
        max_formation_error=ef,
        final_formation_error=ef,
        distance_rmse_to_robot0=[float(abs(x)) for x in d0],
        distance_sd_to_robot0=[0.0] * (n - 1),
        path_length=[0.0] * n,
        end_time=0.0,
        failure_position=[float(x) for x in start.mean(axis=0)],
        start_redraws=redraws,
        max_path_deviation=0.0 if len(wp) else None,
        waypoints_missed=missed,
    )


_KERNEL_PARTS = ("ideal", "reactive", "batch")


def engine_for(scenario: Scenario) -> tuple[str, str, str]:
    """(sensing, controller, plant) part names a scenario runs with (``core.registry``).

    A backend may register its own form of a sensing mode as ``<backend>-<mode>`` (``mujoco-lidar``
    casts the lidar's rays in the physics world); it is used where it exists.
    """
    backend = str(scenario.backend)
    sensing = str(scenario.sensing.mode)
    if f"{backend}-{sensing}" in names("sensing"):
        sensing = f"{backend}-{sensing}"
    return sensing, str(scenario.controller.type), backend


def _run_kernel(
    c: Compiled,
    starts: np.ndarray,
    seeds: Sequence[int],
    logged: Sequence[int],
    chunk: int,
    progress: Callable[[int], None] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """All episodes through the fused kernel, in chunks; returns score, path_len, dist_err, logs and
    each episode's safety keys (``control.safety.guard.summary``), comms keys
    (``comms.plan.episode_summary``) and payload keys (``simulation.payload.payload_summary``, with a
    payload only)."""
    b_total, n = starts.shape[0], starts.shape[1]
    # nothing logged: the kernel writes no row, so one row stands in for the whole horizon
    n_rows = c.n_steps // c.log_every + 1 if logged else 1
    log = np.zeros((max(len(logged), 1), n_rows, n, K.LOG_FIELDS))
    log_zeta = np.zeros((max(len(logged), 1), n_rows, n, 2))
    log_ref = np.zeros((max(len(logged), 1), n_rows, 2))
    slot = -np.ones(b_total, dtype=np.int64)
    for k, e in enumerate(logged):
        slot[e] = k
    metrics = np.zeros((b_total, S.score_size(len(c.goal_path))))
    path_len = np.zeros((b_total, n))
    dist_err = np.zeros((b_total, n, 2))
    sstats = np.zeros((b_total, n, G.STAT_SIZE))
    payload = c.payload if c.payload is not None else PL.payload_tables_off()
    pay = np.zeros((b_total, PL.STATE_SIZE))
    w = c.world
    dofs = desired_offsets(c.desired)
    dstar0 = S.formation_constants(c.desired)
    lk = c.links
    link_stats = np.zeros((b_total, K.LINK_STATS))
    seed_arr = np.asarray(seeds, dtype=np.int64)
    tk = c.takeover if c.takeover is not None else TK.no_tables()
    taken = np.zeros((b_total, 3))
    taken[:, 1] = np.nan
    # chunks are the progress bar's steps; without one, one call (no thread idles at each end)
    step = chunk if progress is not None else b_total
    lean = L.ENABLED and L.eligible(c)  # the filter's counters stay zero: it never ran
    for lo in range(0, b_total, step):
        hi = min(b_total, lo + step)
        # episodes end at different times: small chunks keep both threads busy to the end
        with numba.parallel_chunksize(4):
            if lean:  # the common case without the general machinery, bit for bit (simulation.lean)
                L.lean_batch(
                    starts[lo:hi], dofs, dstar0, c.desired_rel, c.nbr, c.nbr_w, c.nbr_cnt, w.kinds, w.circles,
                    w.segments, w.seg_range, c.offsets, c.ref_path, c.ref_cum, c.goal_path,
                    (lk.fail_step, lk.score_from, dofs), c.params, c.c_f, c.n_steps, c.log_every, slot[lo:hi],
                    metrics[lo:hi], path_len[lo:hi], dist_err[lo:hi], log, log_zeta, log_ref, tk,
                    taken[lo:hi],
                )  # fmt: skip
            else:
                K.simulate_batch(
                    starts[lo:hi], dofs, dstar0, c.desired_rel, c.nbr, c.nbr_w, c.nbr_cnt, w.kinds, w.circles,
                    w.segments, w.seg_range, c.offsets, c.ref_path, c.ref_cum, c.goal_path, c.params, c.c_f,
                    c.safety, c.n_steps, c.log_every, slot[lo:hi], metrics[lo:hi], path_len[lo:hi],
                    dist_err[lo:hi], sstats[lo:hi], payload, pay[lo:hi], log, log_zeta, log_ref,
                    (lk.params, lk.fail_step, lk.edge_tag, lk.score_from), seed_arr[lo:hi],
                    link_stats[lo:hi], tk, taken[lo:hi],
                )  # fmt: skip
        if progress is not None:
            progress(hi - lo)
    extras = G.summaries(sstats)
    if lk.enabled:  # no comms keys without comms
        extras = [e | episode_summary(lk, link_stats[b]) for b, e in enumerate(extras)]
    if c.takeover is not None:
        extras = [e | TK.episode_summary(taken[b]) for b, e in enumerate(extras)]
    if c.payload is not None:
        dt = float(c.params[P.DT])
        extras = [e | PL.payload_summary(pay[b], dt) for b, e in enumerate(extras)]
    return metrics, path_len, dist_err, log, log_zeta, log_ref, extras


def _compile_or_unreachable(s: Scenario, takeover: float | None = None) -> tuple[Any, str | None]:
    """The compiled scenario (``takeover`` as :func:`compile_scenario`'s), and the planner's message
    when no path exists for the formation (then compiled without planning: every episode ends at its
    start as ``unreachable``)."""
    try:
        return compile_scenario(s, takeover), None
    except ValueError as err:
        from omniform.planning.scenario import UnreachableGoalError

        if not isinstance(err, UnreachableGoalError):
            raise
        unreachable = str(err)
        logging.getLogger("omniform.planning").warning("%s; every episode ends as unreachable", unreachable)
        off = s.planning.model_copy(update={"enabled": False})
        return compile_scenario(s.model_copy(update={"planning": off})), unreachable


def _trajectory(
    s: Scenario,
    c: Any,
    metrics: np.ndarray,
    k: int,
    log: np.ndarray,
    log_zeta: np.ndarray,
    log_ref: np.ndarray,
    log_yaw: np.ndarray | None,
    planned: np.ndarray | None,
    episode: int,
    seed: int,
) -> Trajectory:
    """Logged episode ``episode`` (row ``k`` of the logs, (L, rows, N, ·)) up to its end."""
    dt = float(c.params[P.DT])
    end_step = round(metrics[S.M_END_TIME] / dt)
    rows = max(1, -(-end_step // c.log_every))
    steps = np.arange(rows) * c.log_every
    ref_xy = c.ref_path[:, :2]
    vel = log[k, :rows, :, 2:4]
    return Trajectory(
        t=steps * dt,
        positions=log[k, :rows, :, 0:2].copy(),
        velocities=vel.copy(),
        commands=log[k, :rows, :, 4:6].copy(),
        zeta=log_zeta[k, :rows].copy(),
        wheel_speeds=wheel_speeds(vel, 0.0, float(s.robot.wheel_base), float(s.robot.wheel_radius)),
        centroid_reference=log_ref[k, :rows].copy(),
        obstacle_offsets=c.offsets[steps].copy(),
        formation_error=formation_error(log[k, :rows, :, 0:2], c.desired, s.formation.edge_array()),
        yaw=np.zeros((rows, log.shape[2])) if log_yaw is None else log_yaw[k, :rows].copy(),
        # the global plan: the DWA's last one, or the reactive reference (x, y) when it was planned
        planned_path=planned if planned is not None else (ref_xy.copy() if s.planning.enabled else None),
        episode=episode,
        seed=seed,
    )


def _choose_engine(s: Scenario, engine: str, watched: bool = False) -> tuple[tuple[str, str, str], bool]:
    """(the parts the scenario needs, whether the fused kernel runs them) for ``engine`` "auto" |
    "kernel" | "stepper"; ValueError for another name or a kernel asked for parts it lacks.
    ``watched``: every step is watched (``on_step``), which only the stepped engine can give."""
    parts = engine_for(s)
    if engine not in ("auto", "kernel", "stepper"):
        raise ValueError(f"engine must be 'auto', 'kernel' or 'stepper', not {engine!r}")
    if engine == "kernel" and parts != _KERNEL_PARTS:
        raise ValueError(f"the fused kernel runs {_KERNEL_PARTS}, not {parts}")
    if engine == "kernel" and watched:
        raise ValueError("on_step needs the stepped engine; the fused kernel has no steps to watch")
    return parts, parts == _KERNEL_PARTS and engine != "stepper" and not watched


def _run_stepper(
    s: Scenario,
    c: Any,
    starts: np.ndarray,
    seeds: list[int],
    parts: tuple[str, str, str],
    logged: list[int],
    progress: Callable[[int], None] | None,
    on_step: Callable[[Any], None] | None,
) -> Any:
    """The batch in the stepped engine (``run_stepped``'s outcome) with the engine's parts."""
    from omniform.core.types import Setup
    from omniform.simulation.runner import run_stepped

    setup = Setup(s, c, starts, seeds)
    return run_stepped(setup, *parts, logged=logged, progress=progress, on_step=on_step)


def run_batch(
    scenario: Scenario,
    episodes: int | None = None,
    seed: int | None = None,
    log_episodes: Sequence[int] = (0,),
    chunk: int = 512,
    progress: Callable[[int], None] | None = None,
    engine: str = "auto",
    on_step: Callable[[Any], None] | None = None,
) -> BatchResult:
    """Run a scenario's episodes: a :class:`BatchResult` with one :class:`EpisodeResult` per episode.

    Args:
        scenario: a validated :class:`omniform.config.Scenario`.
        episodes: number of episodes B (default ``sim.episodes``).
        seed: base seed S (default ``sim.seed``); episode b uses seed S + b.
        log_episodes: episode indices whose trajectories are logged.
        chunk: episodes per kernel call (the progress bar's steps; one call without ``progress``).
        progress: called with the number of episodes finished (after each chunk, or as they end).
        engine: "auto" (the fused kernel where it applies, else the stepped engine), "kernel" or
            "stepper" (to force one; the kernel covers ideal sensing + reactive + 2D only).
        on_step: called with the ``EpisodeStepper`` at the start and after every step (a live
            view); the episodes then run in the stepped engine, in this process.

    Raises:
        MemoryBudgetError: the run's arrays would not fit in the memory available
            (``simulation.budget``), found before any is allocated.
    """
    s, decision = resolve_planning(scenario)
    used = decision.summary(scenario.planning.enabled)
    b_total = int(episodes if episodes is not None else s.sim.episodes)
    if b_total < 1:
        raise ValueError("the number of episodes must be at least 1")
    base = int(seed if seed is not None else s.sim.seed)
    parts, use_kernel = _choose_engine(s, engine, watched=on_step is not None)
    logged = sorted({e for e in log_episodes if 0 <= e < b_total})
    check_run(s, b_total, logged)
    take = TK.takeover_after(scenario, decision)
    c, unreachable = _compile_or_unreachable(s, take)
    used["takeover"] = take if c.takeover is not None else None
    t0 = time.perf_counter()
    seeds = [episode_seed(base, b) for b in range(b_total)]
    starts, redraws = draw_starts(
        c.start, float(s.robots.start_noise_sd), float(s.robots.radius), c.world, c.offsets[0], seeds,
        int(s.robots.max_start_redraws),
    )  # fmt: skip
    w = c.world
    if unreachable is not None:
        results = [_unreachable_result(b, seeds[b], starts[b], c, s, int(redraws[b])) for b in range(b_total)]
        wall = time.perf_counter() - t0
        return BatchResult(str(s.name), str(s.controller.type), results, wall, planning=used)
    log_yaw: np.ndarray | None = None
    planned: dict[int, np.ndarray] = {}
    if use_kernel:
        metrics, path_len, dist_err, log, log_zeta, log_ref, extras = _run_kernel(
            c, starts, seeds, logged, chunk, progress
        )
    else:
        out = _run_stepper(s, c, starts, seeds, parts, logged, progress, on_step)
        metrics, path_len, dist_err = out.score, out.path_len, out.dist_err
        log, log_zeta, log_ref = out.log, out.log_zeta, out.log_ref
        extras, log_yaw, planned = out.extras, out.log_yaw, out.planned
    wall = time.perf_counter() - t0
    results = _episode_results(
        seeds, metrics, path_len, dist_err, redraws, w.n_obstacles > 0, extras, len(c.goal_path),
        float(c.params[P.WAYPOINT_RADIUS]),
    )
    if c.takeover is not None:
        used["takeovers"] = sum(1 for r in results if r.extras.get("takeovers", 0) > 0)
    if c.links.enabled:
        for r in results:
            r.extras["robots_failed"] = failed_by(c.links, r.end_time, float(c.params[P.DT]))
    trajectories = {
        e: _trajectory(s, c, metrics[e], k, log, log_zeta, log_ref, log_yaw, planned.get(e), e, seeds[e])
        for k, e in enumerate(logged)
    }
    return BatchResult(str(s.name), str(s.controller.type), results, wall, trajectories, gains_used(s), used)


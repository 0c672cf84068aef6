"""The stepped batch engine: sense → control → plant → score, one time step at a time.

The fused kernel (:mod:`omniform.simulation.kernel`) covers ideal sensing with the reactive
controller on the kinematic plant. Everything else runs here, with three exchangeable parts:

* a :class:`Sensing` turns the simulator's ground truth into each robot's local
  :class:`Observation` (``ideal`` here; ``lidar`` casts scans and runs perception);
* a :class:`Controller` turns observations and the robot's own odometry into velocity commands
  (``reactive`` here; ``dwa``);
* a :class:`Plant` applies the commands (the kinematic actuator model here; MuJoCo physics).

Each part is looked up by name in a registry (:func:`register`), imported only when a scenario
asks for it. The loop over time is Python; the work inside a step is batched numba over episodes,
so B episodes cost little more than one. Scoring uses :mod:`omniform.simulation.scoring`, as the
fused kernel does, so results are comparable across parts; with ideal + reactive + kinematic the
stepper reproduces the fused kernel (tests/simulation/test_stepper.py).
"""

from __future__ import annotations

import importlib
import itertools
import multiprocessing
import os
import queue
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

import numba
import numpy as np

from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.params import robot_formation_gains
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation import stepper_kernels as SK  # noqa: N812
from omniform.simulation.compile import Compiled

LOG_FIELDS = 6  # px, py, vx, vy, ux, uy per robot, as in the fused kernel
PARALLEL_MIN_EPISODES = 64


@dataclass
class Observation:
    """Every robot's local observation at one step; vectors in world-aligned axes with the robot at
    the origin (a sensing that measures in the robot frame rotates by the robot's own heading).

    Attributes:
        rel: (B, N, K, 2) p_j − p_i for graph-neighbour slot k (``formation.graph.neighbour_table``).
        rel_valid: (B, N, K) bool; False where the neighbour is not seen (its weight becomes 0).
        away: (B, N, M, 2) p_i − q for the obstacle boundary points q the robot senses.
        away_count: (B, N) valid rows of ``away``.
        robots: (B, N, R, 2) p_i − p_j for the other robots the robot senses (any robot, centres).
        robots_count: (B, N) valid rows of ``robots``.
    """

    rel: np.ndarray
    rel_valid: np.ndarray
    away: np.ndarray
    away_count: np.ndarray
    robots: np.ndarray
    robots_count: np.ndarray

    @classmethod
    def empty(cls, b: int, n: int, k: int, m: int, r: int) -> Observation:
        """Zeroed arrays for B episodes, N robots, K neighbour slots, M obstacle points, R robots."""
        return cls(
            rel=np.zeros((b, n, max(k, 1), 2)),
            rel_valid=np.zeros((b, n, max(k, 1)), dtype=np.bool_),
            away=np.zeros((b, n, max(m, 1), 2)),
            away_count=np.zeros((b, n), dtype=np.int64),
            robots=np.zeros((b, n, max(r, 1), 2)),
            robots_count=np.zeros((b, n), dtype=np.int64),
        )


@dataclass
class Odometry:
    """What each robot knows of itself: position (B, N, 2), velocity (B, N, 2), heading (B, N)."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray


@dataclass
class GroundTruth:
    """The simulator's state at a step, for sensing and scoring only (never for a controller).

    Attributes:
        step, t: step index and time (s).
        position, velocity: (B, N, 2); yaw: (B, N).
        closest: (B, N, K, 3) closest boundary point (x, y) of every obstacle to every robot, distance.
        distances: (B, N, N) robot centre distances.
        offsets: (K, 2) obstacle displacements from their scenario geometry.
        active: (B,) bool, episodes still running.
    """

    step: int
    t: float
    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray
    closest: np.ndarray
    distances: np.ndarray
    offsets: np.ndarray
    active: np.ndarray


@dataclass
class Setup:
    """What a part's factory gets: the scenario, its compiled arrays, the episodes' starts and seeds."""

    scenario: Scenario
    compiled: Compiled
    starts: np.ndarray
    seeds: Sequence[int]
    first_episode: int = 0  # index in the whole run of this setup's episode 0 (runs split over processes)

    @property
    def episodes(self) -> int:
        return int(self.starts.shape[0])

    @property
    def robots(self) -> int:
        return int(self.starts.shape[1])


class Sensing(Protocol):
    """Produces observations; may add per-episode entries to the run summary."""

    def observe(self, truth: GroundTruth) -> Observation: ...

    def episode_extras(self, b: int) -> dict[str, Any]: ...


class Controller(Protocol):
    """Produces commands from local information.

    Attributes:
        zeta: (B, N, 2) the broadcast avoidance state ζ (logged; zeros if the law has none).
        ref_s: (B, N) each robot's progress along the centroid reference (arc length, m); the
            scorer counts a path as done when every robot's reference has reached its end.
        abort: (B,) int, a ``scoring`` status code (e.g. ``ST_UNREACHABLE``) to end an episode with,
            0 to go on.
    """

    zeta: np.ndarray
    ref_s: np.ndarray
    abort: np.ndarray

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(u (B, N, 2) velocity commands in m/s, ω (B, N) yaw-rate commands in rad/s).

        ``centroid`` (B, 2) is the true centroid, which only the thesis' central-coordinator option
        may read.
        """
        ...

    def episode_extras(self, b: int) -> dict[str, Any]: ...


class Plant(Protocol):
    """Applies commands. ``position``/``velocity`` (B, N, 2), ``yaw`` (B, N) after each step;
    ``contact`` (B,) bool marks a physical collision the plant detected itself (or is None)."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray
    contact: np.ndarray | None

    def step(self, step: int, u: np.ndarray, omega: np.ndarray, active: np.ndarray) -> None: ...

    def episode_extras(self, b: int) -> dict[str, Any]: ...


Factory = Callable[[Setup], Any]
_REGISTRY: dict[str, dict[str, str | Factory]] = {
    "sensing": {
        "ideal": "omniform.simulation.stepper:IdealSensing",
        "lidar": "omniform.perception.sensing:LidarSensing",
        "mujoco-lidar": "omniform.simulation.mujoco.sensing:MujocoLidarSensing",
    },
    "controller": {
        "reactive": "omniform.simulation.stepper:ReactiveController",
        "dwa": "omniform.control.dwa_controller:DWAController",
    },
    "plant": {
        "batch": "omniform.simulation.stepper:KinematicPlant",
        "mujoco": "omniform.simulation.mujoco.plant:MujocoPlant",
    },
}


def register(kind: str, name: str, target: str | Factory) -> None:
    """Make a part available by name: ``kind`` is "sensing", "controller" or "plant"; ``target`` a
    factory taking a :class:`Setup`, or "module:attribute" naming one (imported on first use)."""
    if kind not in _REGISTRY:
        raise ValueError(f"unknown part kind {kind!r}; expected one of {sorted(_REGISTRY)}")
    _REGISTRY[kind][name] = target


def make_part(kind: str, name: str, setup: Setup) -> Any:
    """Build the registered part ``name`` of ``kind`` for ``setup``."""
    table = _REGISTRY[kind]
    if name not in table:
        raise ValueError(f"no {kind} named {name!r}; available: {', '.join(sorted(table))}")
    target = table[name]
    if isinstance(target, str):
        module, attr = target.split(":")
        target = getattr(importlib.import_module(module), attr)
        table[name] = target
    return target(setup)


class IdealSensing:
    """Exact observations from ground truth: every neighbour, every obstacle's closest boundary
    point, every other robot."""

    def __init__(self, setup: Setup):
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        self.compiled = c
        self.obs = Observation.empty(b, n, c.nbr.shape[1], c.world.n_obstacles, n - 1)

    def observe(self, truth: GroundTruth) -> Observation:
        c = self.compiled
        o = self.obs
        SK.ideal_observation(
            truth.position, truth.closest, truth.distances, c.nbr, c.nbr_cnt, truth.active,
            o.rel, o.rel_valid, o.away, o.away_count, o.robots, o.robots_count,
        )
        if c.world.n_obstacles == 0:
            o.away_count[:] = 0
        return o

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}


class ReactiveController:
    """The reactive law (eq. 3.2–3.11) for every robot, state (ζ, γ, ρ, reference progress) per
    (episode, robot)."""

    def __init__(self, setup: Setup):
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        self.compiled = c
        self.zeta = np.zeros((b, n, 2))
        self.gamma = np.zeros((b, n, 2))
        self.rho = np.zeros((b, n, 2))
        self.e_prev = np.zeros((b, n, 2))
        self.q = np.zeros((b, n, 2))
        self.ref_s = np.zeros((b, n))
        self.abort = np.zeros(b, dtype=np.int64)
        self.u = np.zeros((b, n, 2))
        self.omega = np.zeros((b, n))
        # the fused kernel's summation order, so both engines agree to the last bit
        cen = [sum(c.desired[j, a] / n for j in range(n)) for a in range(2)]
        self.dofs = np.array([[cen[a] - c.desired[i, a] for a in range(2)] for i in range(n)])
        self.c_f = robot_formation_gains(setup.scenario, [list(c.nbr_w[i, : c.nbr_cnt[i]]) for i in range(n)])
        self._first = True

    def command(
        self, step: int, odom: Odometry, obs: Observation, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        c = self.compiled
        SK.reactive_batch(
            self._first, odom.position, centroid, obs.rel, obs.rel_valid, obs.away, obs.away_count,
            obs.robots, obs.robots_count, c.nbr, c.nbr_w, c.nbr_cnt, c.desired_rel, self.dofs, c.ref_path,
            c.ref_cum, c.params, active, self.zeta, self.gamma, self.rho, self.e_prev, self.q, self.ref_s,
            self.c_f, self.u,
        )
        self._first = False
        return self.u, self.omega

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}


class KinematicPlant:
    """p' = v with v from the actuator model (thesis §4.2.2); heading integrates ω."""

    def __init__(self, setup: Setup):
        self.params = setup.compiled.params
        self.position = setup.starts.astype(np.float64, copy=True)
        self.velocity = np.zeros_like(self.position)
        self.yaw = np.zeros(self.position.shape[:2])
        self.contact: np.ndarray | None = None

    def step(self, step: int, u: np.ndarray, omega: np.ndarray, active: np.ndarray) -> None:
        SK.kinematic_step(u, omega, self.velocity, self.position, self.yaw, active, self.params)

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}


@dataclass
class SteppedRun:
    """Raw outputs of :func:`run_stepped`, shaped like the fused kernel's (see ``engine``)."""

    score: np.ndarray
    path_len: np.ndarray
    dist_err: np.ndarray
    log: np.ndarray
    log_zeta: np.ndarray
    log_ref: np.ndarray
    extras: list[dict[str, Any]] = field(default_factory=list)
    log_yaw: np.ndarray | None = None
    planned: dict[int, np.ndarray] = field(default_factory=dict)  # logged episode → its last global plan


def run_stepped(
    setup: Setup,
    sensing: str,
    controller: str,
    plant: str,
    logged: Sequence[int] = (),
    progress: Callable[[int], None] | None = None,
    workers: int | None = None,
) -> SteppedRun:
    """Step every episode of ``setup`` to its end with the named parts.

    Episodes are independent, so a large batch is split into contiguous slices stepped in
    separate processes (one numba thread each): a parallel region per step would cost more to
    launch than a step takes, and far more on a loaded machine. Results do not depend on the split.

    Args:
        setup: scenario, compiled arrays, starts (B, N, 2) and seeds.
        sensing, controller, plant: registered part names.
        logged: episode indices whose trajectories are logged (every ``sim.log_every`` steps).
        progress: called with the number of episodes that finished since the last call.
        workers: processes to use; default one per CPU for B ≥ ``PARALLEL_MIN_EPISODES``, else 1.
    """
    b_total = setup.episodes
    if workers is None:
        workers = (os.cpu_count() or 1) if b_total >= PARALLEL_MIN_EPISODES else 1
    workers = max(1, min(int(workers), b_total))
    if workers == 1:
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            return _run(setup, sensing, controller, plant, logged, progress)
        finally:
            numba.set_num_threads(threads)
    bounds = np.linspace(0, b_total, workers + 1).round().astype(int)
    slices = [(int(lo), int(hi)) for lo, hi in itertools.pairwise(bounds) if hi > lo]
    ctx = multiprocessing.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(len(slices), mp_context=ctx) as pool:
        events = manager.Queue()
        futures = []
        for lo, hi in slices:
            sub = Setup(
                setup.scenario, setup.compiled, setup.starts[lo:hi], list(setup.seeds[lo:hi]),
                setup.first_episode + lo,
            )
            mine = [e - lo for e in logged if lo <= e < hi]
            futures.append(pool.submit(_run_slice, sub, sensing, controller, plant, mine, events, _REGISTRY))
        done = 0
        while done < b_total:
            try:
                k = events.get(timeout=0.5)
            except queue.Empty:
                if all(f.done() for f in futures):
                    break
                continue
            done += k
            if progress is not None:
                progress(k)
        parts = [f.result() for f in futures]
    return _merge(parts, slices, logged)


def _run_slice(
    setup: Setup,
    sensing: str,
    controller: str,
    plant: str,
    logged: Sequence[int],
    events: Any,
    registry: dict[str, dict[str, str | Factory]],
) -> SteppedRun:
    """One process's share of :func:`run_stepped` (single numba thread)."""
    for kind, table in registry.items():
        _REGISTRY[kind].update(table)
    numba.set_num_threads(1)
    return _run(setup, sensing, controller, plant, logged, events.put)


def _merge(
    parts: Sequence[SteppedRun], slices: Sequence[tuple[int, int]], logged: Sequence[int]
) -> SteppedRun:
    """The slices' outputs as one run (logs in the order of ``logged``)."""
    first = parts[0]
    log = np.zeros((max(len(logged), 1), *first.log.shape[1:]))
    log_zeta = np.zeros((max(len(logged), 1), *first.log_zeta.shape[1:]))
    log_yaw = np.zeros((max(len(logged), 1), *first.log_zeta.shape[1:3]))
    plans: dict[int, np.ndarray] = {}
    log_ref = np.zeros((max(len(logged), 1), *first.log_ref.shape[1:]))
    for k, e in enumerate(logged):
        for part, (lo, hi) in zip(parts, slices, strict=True):
            if lo <= e < hi:
                j = [x - lo for x in logged if lo <= x < hi].index(e - lo)
                log[k], log_zeta[k], log_ref[k] = part.log[j], part.log_zeta[j], part.log_ref[j]
                if part.log_yaw is not None:
                    log_yaw[k] = part.log_yaw[j]
                if (e - lo) in part.planned:
                    plans[e] = part.planned[e - lo]
    return SteppedRun(
        score=np.concatenate([p.score for p in parts]),
        path_len=np.concatenate([p.path_len for p in parts]),
        dist_err=np.concatenate([p.dist_err for p in parts]),
        log=log,
        log_zeta=log_zeta,
        log_ref=log_ref,
        extras=[x for p in parts for x in p.extras],
        log_yaw=log_yaw,
        planned=plans,
    )


def _run(
    setup: Setup,
    sensing: str,
    controller: str,
    plant: str,
    logged: Sequence[int],
    progress: Callable[[int], None] | None,
) -> SteppedRun:
    c = setup.compiled
    b_total, n = setup.episodes, setup.robots
    sense = make_part("sensing", sensing, setup)
    ctrl = make_part("controller", controller, setup)
    pl = make_part("plant", plant, setup)
    w = c.world
    n_obs = max(w.n_obstacles, 1)
    dstar0, n_edges = S.formation_constants(c.desired, c.nbr, c.nbr_cnt)
    sc = np.zeros((b_total, S.score_size(len(c.goal_path))))
    for b in range(b_total):
        S.score_init(sc[b])
    dist_err = np.zeros((b_total, n, 2))
    path_len = np.zeros((b_total, n))
    cp = np.zeros((b_total, n, n_obs, 3))
    pair = np.zeros((b_total, n, n))
    cen = np.zeros((b_total, 2))
    rows = c.n_steps // c.log_every + 1
    slots = {e: k for k, e in enumerate(logged)}
    log = np.zeros((max(len(slots), 1), rows, n, LOG_FIELDS))
    log_zeta = np.zeros((max(len(slots), 1), rows, n, 2))
    log_yaw = np.zeros((max(len(slots), 1), rows, n))
    log_ref = np.zeros((max(len(slots), 1), rows, 2))
    kinds = w.kinds if w.n_obstacles else np.zeros(0, dtype=np.int64)
    p_old = pl.position.copy()
    dt = float(c.params[P.DT])
    # a plant that detects collisions physically (MuJoCo contacts) is their only judge: the scorer
    # then treats the robots as points, and the plant reports the bodies' clearances itself
    score_prm = c.params
    if pl.contact is not None:
        score_prm = c.params.copy()
        score_prm[P.RADIUS] = 0.0
    running = b_total
    for step in range(c.n_steps + 1):
        off = c.offsets[step]
        ref_min = ctrl.ref_s.min(axis=1)
        S.score_batch(
            step, pl.position, p_old, kinds, w.circles, w.segments, w.seg_range, off, c.nbr, c.nbr_cnt,
            c.desired_rel, dstar0, n_edges, ref_min, c.ref_path, c.ref_cum, c.goal_path, score_prm, sc,
            dist_err, cp, pair,
        )
        if pl.contact is not None:
            hit = pl.contact & (sc[:, S.M_STATUS] == S.ST_RUNNING)
            _end(sc, hit, S.ST_COLLISION, pl.position)
        active = sc[:, S.M_STATUS] == S.ST_RUNNING
        now = int(active.sum())
        if progress is not None and now < running:
            progress(running - now)
        running = now
        if running == 0 or step == c.n_steps:
            break
        truth = GroundTruth(step, step * dt, pl.position, pl.velocity, pl.yaw, cp, pair, off, active)
        obs = sense.observe(truth)
        if setup.scenario.controller.centroid == "coordinator":
            SK.centroids(pl.position, cen)
        row = step // c.log_every if step % c.log_every == 0 else -1
        for e, k in slots.items():
            if row >= 0 and active[e]:
                log[k, row, :, 0:2] = pl.position[e]
                log_zeta[k, row] = ctrl.zeta[e]
                log_ref[k, row] = _path_point(c.ref_path, c.ref_cum, ref_min[e])
                log_yaw[k, row] = pl.yaw[e]
        # a plant with its own odometry (MuJoCo: dead reckoning with drift) reports it; else the truth
        odom = pl.odometry() if hasattr(pl, "odometry") else Odometry(pl.position, pl.velocity, pl.yaw)
        u, omega = ctrl.command(step, odom, obs, cen, active)
        aborted = (ctrl.abort != 0) & active
        if aborted.any():
            for code in np.unique(ctrl.abort[aborted]):
                _end(sc, aborted & (ctrl.abort == code), int(code), pl.position)
            active = active & ~aborted
        p_old[active] = pl.position[active]
        pl.step(step, u, omega, active)
        speed = np.sqrt(pl.velocity[..., 0] ** 2 + pl.velocity[..., 1] ** 2)
        path_len[active] += speed[active] * dt
        for e, k in slots.items():
            if row >= 0 and active[e]:
                log[k, row, :, 4:6] = u[e]
                log[k, row, :, 2:4] = pl.velocity[e]
    for b in range(b_total):
        S.score_finish(sc[b], pl.position[b], c.params)
    extras = [
        {**sense.episode_extras(b), **ctrl.episode_extras(b), **pl.episode_extras(b)} for b in range(b_total)
    ]
    if progress is not None and running:
        progress(running)
    planned = {}
    if hasattr(ctrl, "planned_path"):
        for e in slots:
            path = ctrl.planned_path(e)
            if path is not None and len(path):
                planned[e] = np.asarray(path, dtype=np.float64)
    return SteppedRun(sc, path_len, dist_err, log, log_zeta, log_ref, extras, log_yaw, planned)


def _end(sc: np.ndarray, mask: np.ndarray, status: int, position: np.ndarray) -> None:
    """End the episodes in ``mask`` with ``status`` at their current centroid."""
    if not mask.any():
        return
    sc[mask, S.M_STATUS] = status
    cen = position[mask].mean(axis=1)
    sc[mask, S.M_EVENT_X] = cen[:, 0]
    sc[mask, S.M_EVENT_Y] = cen[:, 1]


def _path_point(path: np.ndarray, cum: np.ndarray, s: float) -> np.ndarray:
    return np.asarray(SK.path_point(path, cum, float(s)))

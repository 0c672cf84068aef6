"""The episode stepper: a batch of episodes stepped sense → control → plant → score.

:class:`EpisodeStepper` is the one loop every driver of an episode uses: the CLI engines (through
:func:`omniform.simulation.runner.run_stepped`), the ROS 2 bridge and the learning environments.

* :meth:`~EpisodeStepper.reset` builds the parts (looked up by name in :mod:`omniform.core.registry`,
  or given as objects) and scores the start;
* :meth:`~EpisodeStepper.observe` gives every robot's local observation of the current state (and
  its odometry);
* :meth:`~EpisodeStepper.act` applies velocity commands through the plant and scores the new state;
* :meth:`~EpisodeStepper.step` is observe → the controller part's command → act;
* :meth:`~EpisodeStepper.result` closes the episodes and returns the raw scores and logs.

Work inside a step is batched numba over episodes, so B episodes cost little more than one.
Scoring uses :mod:`omniform.simulation.scoring`, as the fused kernel does, so results are
comparable across parts; with ideal + reactive + kinematic the stepper reproduces the fused kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.control.reactive.batch import desired_offsets
from omniform.control.reference import path_point
from omniform.core.registry import make_part
from omniform.core.types import ST_COLLISION, ST_RUNNING, GroundTruth, Observation, Odometry, Setup
from omniform.planning import takeover as TK  # noqa: N812
from omniform.simulation import payload as PL  # noqa: N812
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.near import new_near, observe_world, robot_pairs, scoring_cutoff

LOG_FIELDS = 6  # px, py, vx, vy, ux, uy per robot, as in the fused kernel


@dataclass
class SteppedRun:
    """Raw outputs of a stepped run, shaped like the fused kernel's (see ``engine``)."""

    score: np.ndarray
    path_len: np.ndarray
    dist_err: np.ndarray
    log: np.ndarray
    log_zeta: np.ndarray
    log_ref: np.ndarray
    extras: list[dict[str, Any]] = field(default_factory=list)
    log_yaw: np.ndarray | None = None
    planned: dict[int, np.ndarray] = field(default_factory=dict)  # logged episode → its last global plan


@njit(cache=True, nogil=True, error_model="numpy")
def centroids(p: np.ndarray, out: np.ndarray) -> None:
    """(B, 2) mean of each episode's (N, 2) positions, summed in the fused kernel's order."""
    n = p.shape[1]
    for b in range(p.shape[0]):
        cx = 0.0
        cy = 0.0
        for i in range(n):
            cx += p[b, i, 0] / n
            cy += p[b, i, 1] / n
        out[b, 0] = cx
        out[b, 1] = cy


@njit(cache=True, nogil=True, error_model="numpy")
def keep_rows(active: np.ndarray, src: np.ndarray, dst: np.ndarray) -> None:
    """dst[b] = src[b] for the active episodes b; src, dst (B, N, 2), active (B,) bool."""
    for b in range(src.shape[0]):
        if active[b]:
            for i in range(src.shape[1]):
                dst[b, i, 0] = src[b, i, 0]
                dst[b, i, 1] = src[b, i, 1]


@njit(cache=True, nogil=True, error_model="numpy")
def add_path(active: np.ndarray, v: np.ndarray, dt: float, path_len: np.ndarray) -> None:
    """path_len (B, N) += ‖v‖·dt for the active episodes (v: (B, N, 2) m/s)."""
    for b in range(v.shape[0]):
        if active[b]:
            for i in range(v.shape[1]):
                path_len[b, i] += math.sqrt(v[b, i, 0] * v[b, i, 0] + v[b, i, 1] * v[b, i, 1]) * dt


def _stretch(stepper: EpisodeStepper) -> Any:
    """The compiled between-scan steps of ``simulation.stretch`` where they apply to the stepper's
    parts, else None."""
    from omniform.simulation.stretch import Stretch

    return Stretch(stepper) if Stretch.applies(stepper) else None


def _part(kind: str, part: Any, setup: Setup) -> Any:
    return make_part(kind, part, setup) if isinstance(part, str) else part


class EpisodeStepper:
    """Every episode of ``setup`` with the given parts, one time step at a time.

    Args:
        setup: scenario, compiled arrays, starts (B, N, 2) and seeds.
        sensing, controller, plant: registered part names, or part objects (``core.parts``); a
            controller of None means the commands come from outside (:meth:`act` with them).
        logged: episode indices whose trajectories are logged (every ``sim.log_every`` steps).

    Attributes:
        step_index: the current step k (time k·dt); active: (B,) bool, episodes still running.
        sensing, controller, plant: the parts.
    """

    def __init__(
        self,
        setup: Setup,
        sensing: Any,
        controller: Any,
        plant: Any,
        logged: Sequence[int] = (),
    ) -> None:
        self.setup = setup
        self._names = (sensing, controller, plant)
        self.logged = list(logged)
        self.reset()

    # --- the loop ----------------------------------------------------------------------------

    def reset(self) -> None:
        """Build the parts anew, zero the scores and logs, and score the start (step 0)."""
        setup = self.setup
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        sensing, controller, plant = self._names
        self.sensing = _part("sensing", sensing, setup)
        self.controller = None if controller is None else _part("controller", controller, setup)
        self.plant = _part("plant", plant, setup)
        self.dt = float(c.params[P.DT])
        self._dstar0 = S.formation_constants(c.desired)
        self._survivors = (c.links.fail_step, c.links.score_from, desired_offsets(c.desired))
        self.score = np.zeros((b, S.score_size(len(c.goal_path))))
        for e in range(b):
            S.score_init(self.score[e])
        self.dist_err = np.zeros((b, n, 2))
        self.path_len = np.zeros((b, n))
        self._cp = np.zeros((b, n, max(c.world.n_obstacles, 1), 3))
        self._pair = np.zeros((b, n, n))
        self._near = tuple(np.stack([a] * b) for a in new_near(n))  # the scorer's pair lists
        self._cen = np.zeros((b, 2))
        rows = c.n_steps // c.log_every + 1
        slots = max(len(self.logged), 1)
        self._slots = {e: k for k, e in enumerate(self.logged)}
        self.log = np.zeros((slots, rows, n, LOG_FIELDS))
        self.log_zeta = np.zeros((slots, rows, n, 2))
        self.log_yaw = np.zeros((slots, rows, n))
        self.log_ref = np.zeros((slots, rows, 2))
        self._kinds = c.world.kinds if c.world.n_obstacles else np.zeros(0, dtype=np.int64)
        self._ref_end = np.full(b, float(c.ref_cum[-1]))
        ctrl = self.controller
        # the scorer's references: the reactive law's own (the planner may hand one a new path), else
        # the compiled one for every episode
        own = getattr(ctrl, "references", None)
        self.refs = own if isinstance(own, TK.References) else TK.References(c.ref_path, c.ref_cum, b)
        # the planner takes over a stalled team (planning.takeover) where a controller can be handed a path
        armed = c.takeover is not None and hasattr(ctrl, "take_over")
        self._take = float(c.params[P.TAKEOVER]) if armed else math.inf
        self.taken = np.zeros((b, 3))
        self.taken[:, 1] = np.nan
        self._since = np.full(b, -math.inf)
        self._p_old = self.plant.position.copy()
        # a plant that detects collisions physically (MuJoCo contacts) is their only judge: the scorer
        # then treats the robots as points, and the plant reports the bodies' clearances itself
        self._score_prm = c.params
        if self.plant.contact is not None:
            self._score_prm = c.params.copy()
            self._score_prm[P.RADIUS] = 0.0
        # the kinematic payload check, unless the plant simulates the payload itself (MuJoCo)
        self._payload = c.payload if not getattr(self.plant, "carries_payload", False) else None
        self.payload_state = np.zeros((b, PL.STATE_SIZE))
        self._first_death = int(c.links.fail_step.min()) if len(c.links.fail_step) else 0
        self.step_index = 0
        self._row = -1
        self._score()

    @property
    def done(self) -> bool:
        """True once every episode ended or the horizon is reached."""
        return not self.active.any() or self.step_index >= self.setup.compiled.n_steps

    @property
    def t(self) -> float:
        """Time of the current step (s)."""
        return self.step_index * self.dt

    def ref_min(self) -> np.ndarray:
        """(B,) the least advanced reference of each episode's live robots (the scorer's path progress).

        Commands from outside follow no reference of the stepper's: the reference counts as at its
        end, so the goal and the stall clock are judged from the centroid alone (the distance to
        the final goal, the waypoints still checked)."""
        if self.controller is None:
            return self._ref_end
        if self.step_index >= self._first_death:  # a robot died: the live ones' references
            alive = self.step_index < self.setup.compiled.links.fail_step
            return self.controller.ref_s[:, alive].min(axis=1)
        return self.controller.ref_s.min(axis=1)

    def truth(self) -> GroundTruth:
        """The ground truth of the current step (for sensing and scoring only)."""
        pl = self.plant
        c = self.setup.compiled
        return GroundTruth(
            self.step_index, self.t, pl.position, pl.velocity, pl.yaw, self._cp, self._pair,
            c.offsets[self.step_index], self.active,
        )

    def odometry(self) -> Odometry:
        """What each robot knows of itself: the plant's own dead reckoning if it has one, else truth."""
        pl = self.plant
        if hasattr(pl, "odometry"):
            return pl.odometry()
        return Odometry(pl.position, pl.velocity, pl.yaw)

    def observe(self) -> tuple[Odometry, Observation]:
        """Every robot's odometry and local observation of the current step; logs the state."""
        obs = self.sensing.observe(self.truth())
        c = self.setup.compiled
        self._row = self.step_index // c.log_every if self.step_index % c.log_every == 0 else -1
        if self._row >= 0 and self._slots:
            ref_min = self.ref_min()
            pl = self.plant
            for e, k in self._slots.items():
                if self.active[e]:
                    self.log[k, self._row, :, 0:2] = pl.position[e]
                    if self.controller is not None:
                        self.log_zeta[k, self._row] = self.controller.zeta[e]
                    ref = self.refs
                    self.log_ref[k, self._row] = path_point(ref.paths[e], ref.cums[e], float(ref_min[e]))
                    self.log_yaw[k, self._row] = pl.yaw[e]
        return self.odometry(), obs

    def centroid(self) -> np.ndarray:
        """(B, 2) the true centroid, which only the thesis' central coordinator may give a controller."""
        if self.setup.scenario.controller.centroid == "coordinator":
            centroids(self.plant.position, self._cen)
        return self._cen

    def act(self, u: np.ndarray, omega: np.ndarray, abort: np.ndarray | None = None) -> None:
        """Apply the commands u (B, N, 2) m/s and ω (B, N) rad/s for one step and score the result.

        ``abort`` (B,) ends episodes with an outcome code (0: go on) before the step.
        """
        active = self.active
        if abort is not None and abort.any():
            aborted = (abort != 0) & active
            for code in np.unique(abort[aborted]):
                self._end(aborted & (abort == code), int(code))
            active = active & ~aborted
        pl = self.plant
        keep_rows(active, pl.position, self._p_old)
        pl.step(self.step_index, u, omega, active)
        add_path(active, pl.velocity, self.dt, self.path_len)
        if self._row >= 0:
            for e, k in self._slots.items():
                if active[e]:
                    self.log[k, self._row, :, 4:6] = u[e]
                    self.log[k, self._row, :, 2:4] = pl.velocity[e]
        self.step_index += 1
        self._score()

    def step(self) -> int:
        """observe → the controller's command → act; returns how many episodes ended."""
        assert self.controller is not None, "a stepper without a controller is driven with act()"
        active = self.active
        odom, obs = self.observe()
        ctrl = self.controller
        u, omega = ctrl.command(self.step_index, odom, obs, self.centroid(), active)
        self.act(u, omega, ctrl.abort)
        return int(np.count_nonzero(active) - np.count_nonzero(self.active))

    def run(
        self,
        progress: Callable[[int], None] | None = None,
        on_step: Callable[[EpisodeStepper], None] | None = None,
        check: Callable[[EpisodeStepper], None] | None = None,
    ) -> SteppedRun:
        """Step to the end (calling ``progress`` with the episodes that finished) and :meth:`result`.

        ``on_step`` is called with the stepper at the start and after every step (a live view);
        ``check`` after every step or compiled stretch of steps (``simulation.stretch``), to call
        the run off by raising.
        """
        running = int(self.active.sum())
        if progress is not None and running < self.setup.episodes:
            progress(self.setup.episodes - running)
        if on_step is not None:
            on_step(self)
        stretch = _stretch(self) if on_step is None else None
        while not self.done:
            if stretch is not None:  # from a scan step up to the next one in one compiled call
                stretch.advance()
                ended = running - int(np.count_nonzero(self.active))
            else:
                ended = self.step()
            running -= ended
            if progress is not None and ended:
                progress(ended)
            if on_step is not None:
                on_step(self)
            if check is not None:
                check(self)
        left = int(self.active.sum())
        out = self.result()
        if progress is not None and left:
            progress(left)
        return out

    def result(self) -> SteppedRun:
        """Close the episodes still running (``timeout`` or ``formation``) and return the outputs."""
        pl = self.plant
        c = self.setup.compiled
        for b in range(self.setup.episodes):
            S.score_finish(self.score[b], pl.position[b], c.params)
        parts = [self.sensing, self.controller, self.plant]
        extras = [
            {k: v for p in parts if p is not None for k, v in p.episode_extras(b).items()}
            for b in range(len(self.score))
        ]
        if self._payload is not None:
            for b, keys in enumerate(extras):
                keys.update(PL.payload_summary(self.payload_state[b], self.dt))
        if self._take < math.inf:
            for b, keys in enumerate(extras):
                keys.update(TK.episode_summary(self.taken[b]))
        planned = {}
        ctrl = self.controller
        if ctrl is not None and hasattr(ctrl, "planned_path"):
            for e in self._slots:
                path = ctrl.planned_path(e)
                if path is not None and len(path):
                    planned[e] = np.asarray(path, dtype=np.float64)
        return SteppedRun(
            self.score, self.path_len, self.dist_err, self.log, self.log_zeta, self.log_ref, extras,
            self.log_yaw, planned,
        )

    # --- scoring -----------------------------------------------------------------------------

    @property
    def active(self) -> np.ndarray:
        """(B,) bool, episodes still running (read from the scores each time: the learning
        environments end episodes in the scores themselves)."""
        return self.score[:, S.M_STATUS] == ST_RUNNING

    def _score(self) -> None:
        c = self.setup.compiled
        w = c.world
        pl = self.plant
        running = self.active if self._payload is not None else None
        score_batch(
            self.step_index, pl.position, self._p_old, self._kinds, w.circles, w.segments, w.seg_range,
            c.offsets[self.step_index], c.nbr, c.nbr_cnt, c.desired_rel, self._dstar0, self._survivors,
            self.ref_min(), self.refs.paths, self.refs.cums, c.goal_path, self._score_prm, self.score,
            self.dist_err, self._cp, self._pair, self._near,
        )
        if running is not None and self._payload is not None:
            PL.payload_batch(self.step_index, pl.position, running, *self._payload, self.payload_state)
        if pl.contact is not None:
            self._end(pl.contact & self.active, ST_COLLISION)
        if self._take < math.inf and self.step_index < c.n_steps:
            self._take_over()

    def _take_over(self) -> None:
        """The planner takes over every running episode whose team made no progress for
        ``planning.takeover`` s (``planning.takeover``; the fused kernel's rule, step for step)."""
        c = self.setup.compiled
        tables, ctrl = c.takeover, self.controller
        assert tables is not None and ctrl is not None
        t = self.t
        sc = self.score
        taken = self.taken
        due = np.zeros(len(sc), dtype=np.bool_)
        TK.due(t, self.active, sc, self._since, taken, self._take, due)
        w = c.world
        for b in np.flatnonzero(due):
            self._since[b] = t
            # the kernel's bookkeeping (path, restarted stall clock, counts), then the path becomes
            # the controller's reference for this episode (it restarts its own state on it)
            path, cum = TK.plan_takeover(
                tables, self.step_index, self.plant.position[b], self._survivors, sc[b], c.goal_path,
                c.params, self._kinds, w.circles, w.segments, w.seg_range, c.offsets[self.step_index],
                taken[b],
            )  # fmt: skip
            if path.shape[0] > 0:
                ctrl.take_over(int(b), path, cum)

    def _end(self, mask: np.ndarray, status: int) -> None:
        """End the episodes in ``mask`` with ``status`` at their current centroid."""
        if not mask.any():
            return
        sc = self.score
        sc[mask, S.M_STATUS] = status
        cen = self.plant.position[mask].mean(axis=1)
        sc[mask, S.M_EVENT_X] = cen[:, 0]
        sc[mask, S.M_EVENT_Y] = cen[:, 1]


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def score_batch(
    step: int,
    p: np.ndarray,
    p_old: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    desired_rel: np.ndarray,
    dstar0: np.ndarray,
    survivors: tuple[np.ndarray, np.ndarray, np.ndarray],
    ref_min: np.ndarray,
    ref_paths: np.ndarray,
    ref_cums: np.ndarray,
    goal_path: np.ndarray,
    prm: np.ndarray,
    sc: np.ndarray,
    dist_err: np.ndarray,
    cp: np.ndarray,
    pair: np.ndarray,
    near: tuple[Any, ...],
) -> None:
    """:func:`~omniform.simulation.near.observe_world` and
    :func:`~omniform.simulation.scoring.score_step` for every running episode of a batch.

    Shapes: p, p_old (B, N, 2); off (K, 2) for this step; survivors as ``score_step``'s;
    ref_min (B,); ref_paths (B, P, 2 or 4) and ref_cums (B, P) each episode's reference and its arc
    lengths (``simulation.stepper``: the same for all but where the planner took over, padded with
    the last vertex); goal_path (W, 2);
    sc (B, score_size(W));
    dist_err (B, N, 2); cp (B, N, K, 3) and pair (B, N, N) outputs (the ideal observation);
    near: the tables of ``simulation.near.new_near`` with a leading B axis (work space).
    """
    for b in prange(p.shape[0]):
        if sc[b, S.M_STATUS] != ST_RUNNING:
            continue
        observe_world(p[b], kinds, circles, segs, seg_range, off, cp[b], pair[b])
        nb = (near[0][b], near[1][b], near[2][b], near[3][b], near[4][b], near[5][b], near[6][b])
        cut = scoring_cutoff(2.0 * prm[P.RADIUS] + prm[P.ROBOT_SAFE], sc[b, S.M_MIN_SEPARATION])
        robot_pairs(p[b], cut, nb)
        S.score_step(
            step, p[b], p_old[b], cp[b], nb, kinds, circles, segs, seg_range, off, nbr, nbr_cnt,
            desired_rel,
            dstar0, survivors, ref_min[b], ref_paths[b], ref_cums[b], goal_path, prm, sc[b], dist_err[b],
        )

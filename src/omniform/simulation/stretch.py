"""The steps between two lidar scans as one compiled loop of the episode stepper.

In lidar mode (the simulated scan, the reactive law, the kinematic plant) a scan comes every
~18 control steps (5.5 Hz at dt = 0.01 s). The steps between scans do no perception: each is the
last scan moved by odometry (``sensors.between_scans``), the law's batch part, the plant, the
path length and the scorer. Driven from Python one step at a time, each of these is a compiled
call, and the Python around them (about 70 µs per step, with numba's dispatch of six calls) was
a fifth of a lidar run, and it holds the GIL, so the slices of a batch on two threads waited on
each other (``simulation.runner``).

:func:`between_scans` runs those steps in one call: the same compiled functions, called in the
same order on the same tables as :meth:`EpisodeStepper.step <omniform.simulation.stepper.EpisodeStepper.step>`
calls them, so every result is the same to the last bit (``tests/simulation/test_stretch.py``
compares the two). A scan step's scan and perception stay in Python (``EpisodeStepper.observe``); its
control, plant and score and those of the steps after it up to the next scan step are one call.
It stops before the next scan step, at the horizon, when no episode runs, or after a step at
which the planner is due to take over (``planning.takeover``, done in Python).
:class:`Stretch` is the stepper's side: which runs it applies to, and the call.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.control.reactive import step as R  # noqa: N812
from omniform.control.reactive.batch import ReactiveController, step_batch
from omniform.control.reference import path_point
from omniform.planning import takeover as TK  # noqa: N812
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.plants import KinematicPlant, kinematic_step
from omniform.simulation.sensors.between_scans import observe_between_scans
from omniform.simulation.sensors.lidar_sensing import LidarSensing
from omniform.simulation.stepper import EpisodeStepper, add_path, centroids, keep_rows

__all__ = ["Stretch", "between_scans"]

_SCAN_EPS = 1e-9  # LidarSensing.observe's tolerance on the scan time


@njit(cache=True, nogil=True, error_model="numpy")
def _ref_min(k: int, state: np.ndarray, fail_step: np.ndarray, first_death: int, out: np.ndarray) -> None:
    """(B,) ``EpisodeStepper.ref_min`` at step k into ``out``: each episode's least reference
    progress over its robots (the live ones from the first death on), NaN if any is NaN."""
    for b in range(state.shape[0]):
        m = math.inf
        for i in range(state.shape[1]):
            if k >= first_death and not k < fail_step[i]:
                continue
            x = state[b, i, R.REF_S]
            if math.isnan(x) or x < m:
                m = x
            if math.isnan(m):
                break
        out[b] = m


@njit(cache=True, nogil=True, error_model="numpy")
def _log_state(
    k: int, row: int, slots: np.ndarray, act: np.ndarray, pos: np.ndarray, yaw: np.ndarray, state: np.ndarray,
    paths: np.ndarray, cums: np.ndarray, ref_min: np.ndarray, logs: tuple[Any, ...],
) -> None:
    """``EpisodeStepper.observe``'s log row of the logged episodes (``slots`` (L,) their indices):
    positions, ζ, the reference point and headings."""
    log, log_zeta, log_yaw, log_ref = logs
    for q in range(slots.shape[0]):
        e = slots[q]
        if not act[e]:
            continue
        for i in range(pos.shape[1]):
            log[q, row, i, 0] = pos[e, i, 0]
            log[q, row, i, 1] = pos[e, i, 1]
            log_zeta[q, row, i, 0] = state[e, i, R.ZETA_X]
            log_zeta[q, row, i, 1] = state[e, i, R.ZETA_Y]
            log_yaw[q, row, i] = yaw[e, i]
        log_ref[q, row, 0], log_ref[q, row, 1] = path_point(paths[e], cums[e], ref_min[e])


@njit(cache=True, nogil=True, error_model="numpy")
def _log_commands(
    row: int, slots: np.ndarray, act: np.ndarray, u: np.ndarray, v: np.ndarray, log: np.ndarray
) -> None:
    """``EpisodeStepper.act``'s log of the commands and applied velocities of the logged episodes."""
    for q in range(slots.shape[0]):
        e = slots[q]
        if not act[e]:
            continue
        for i in range(u.shape[1]):
            log[q, row, i, 4] = u[e, i, 0]
            log[q, row, i, 5] = u[e, i, 1]
            log[q, row, i, 2] = v[e, i, 0]
            log[q, row, i, 3] = v[e, i, 1]


@njit(cache=True, nogil=True, error_model="numpy")
def _takeover_due(
    t: float, act: np.ndarray, sc: np.ndarray, since: np.ndarray, taken: np.ndarray, take: float
) -> bool:
    """Whether ``EpisodeStepper._take_over`` would hand a running episode to the planner now."""
    for b in range(sc.shape[0]):
        stalled = t - max(sc[b, S.S_BEST_T], since[b]) > take
        if act[b] and stalled and taken[b, 0] + taken[b, 2] < TK.MAX_TAKEOVERS:
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")
def between_scans(
    k: int, next_scan: float, n_steps: int, dt: float, plant: tuple[Any, ...], sense: tuple[Any, ...],
    law: tuple[Any, ...], score: tuple[Any, ...], book: tuple[Any, ...], observed: bool,
) -> tuple[int, bool]:
    """Step the batch from step k up to the next scan step (time ≥ ``next_scan``), the horizon
    ``n_steps`` or the end of every episode, as ``EpisodeStepper.step`` would one step at a time.

    Args:
        k: the current step; dt: the time step (s).
        observed: step k was observed already (``EpisodeStepper.observe``: a scan step's scan,
            observation and log row); its control, plant and score follow here.
        plant: (position, velocity, yaw, p_old, path_len, omega, params): the kinematic plant's
            tables (B, N, ...), the stepper's previous positions and path lengths, the law's ω
            commands and the plant's parameter vector;
        sense: ``observe_between_scans``' arguments after ``act``;
        law: ``ReactiveController.step_args``: ``step_batch``'s arguments before ``active`` (the
            position and the centroid table (B, 2) first), between it and ``step`` (the law's state
            and its u (B, N, 2) commands first and third) and after ``step``;
        score: ``score_batch``'s arguments from ``kinds`` on, ``offsets`` (n_steps + 1, K, 2) whole in
            place of one step's, ``ref_min`` (B,) work space in place of the values;
        book: (act (B,) work space, coordinator, log_every, slots (L,), logs (log, log_zeta,
            log_yaw, log_ref), fail_step, first_death, take, since (B,), taken (B, 3)).

    Returns:
        (the step reached, whether the planner is due to take over there).
    """
    pos, vel, yaw, p_old, path_len, omega, plant_prm = plant
    a, b, c = law
    state, u = b[0], b[2]
    (kinds, circles, segs, seg_range, offsets, nbr, nbr_cnt, desired_rel, dstar0, survivors, ref_min,
     paths, cums, goal_path, prm, sc, dist_err, cp, pair, near) = score  # fmt: skip
    act, coordinator, log_every, slots, logs, fail_step, first_death, take, since, taken = book
    while k < n_steps:
        running = False
        for e in range(sc.shape[0]):
            act[e] = sc[e, S.M_STATUS] == S.ST_RUNNING
            running = running or act[e]
        t = k * dt
        if not running or (t >= next_scan - _SCAN_EPS and not observed):
            break
        row = k // log_every if k % log_every == 0 else -1
        if not observed:
            observe_between_scans(t, pos, act, *sense)
            if row >= 0 and slots.shape[0] > 0:
                _ref_min(k, state, fail_step, first_death, ref_min)
                _log_state(k, row, slots, act, pos, yaw, state, paths, cums, ref_min, logs)
        observed = False
        if coordinator:
            centroids(pos, a[1])
        step_batch(*a, act, *b, k, *c)  # type: ignore[call-arg]
        keep_rows(act, pos, p_old)
        kinematic_step(u, omega, vel, pos, yaw, act, plant_prm)
        add_path(act, vel, dt, path_len)
        if row >= 0 and slots.shape[0] > 0:
            _log_commands(row, slots, act, u, vel, logs[0])
        k += 1
        _ref_min(k, state, fail_step, first_death, ref_min)
        S.score_batch(
            k, pos, p_old, kinds, circles, segs, seg_range, offsets[k], nbr, nbr_cnt, desired_rel, dstar0,
            survivors, ref_min, paths, cums, goal_path, prm, sc, dist_err, cp, pair, near,
        )
        if take < math.inf and k < n_steps:
            for e in range(sc.shape[0]):
                act[e] = sc[e, S.M_STATUS] == S.ST_RUNNING
            if _takeover_due(k * dt, act, sc, since, taken, take):
                return k, True
    return k, False


class Stretch:
    """The stepper's side of :func:`between_scans`, for a stepper whose parts are exactly the lidar
    sensing (without the odometry relay of ``comms``), the reactive law and the kinematic plant,
    with no payload check (:meth:`applies`)."""

    def __init__(self, stepper: EpisodeStepper) -> None:
        self.st = stepper
        b = stepper.setup.episodes
        self._act = np.zeros(b, dtype=np.bool_)
        self._ref_min = np.zeros(b)
        self._slots = np.array(list(stepper._slots), dtype=np.int64)

    @staticmethod
    def applies(stepper: EpisodeStepper) -> bool:
        """Whether :func:`between_scans` steps exactly as the stepper's parts would."""
        return (
            type(stepper.sensing) is LidarSensing and stepper.sensing.relay is None
            and type(stepper.controller) is ReactiveController and type(stepper.plant) is KinematicPlant
            and stepper._payload is None and stepper.plant.contact is None
        )  # fmt: skip

    def advance(self) -> None:
        """Step the current step (a scan step: its scan and observation from Python, through
        ``EpisodeStepper.observe``) and the following ones up to the next scan step, or the end."""
        st = self.st
        sen = st.sensing
        observed = st.t >= sen.next_scan - _SCAN_EPS
        if observed:
            st.observe()
        c = st.setup.compiled
        pl = st.plant
        ctrl = st.controller
        assert isinstance(ctrl, ReactiveController)
        o = sen.obs
        odom = st.odometry()
        law = ctrl.step_args(odom, o, st._cen)
        sense = (
            sen.scan_rel, sen.scan_vel, sen.scan_pos, sen.scan_t, sen.scan_away, sen.scan_count,
            sen.others_idx, sen.slot_track, sen.slot_valid, sen.robot_order, sen.robot_count, sen.compensate,
            sen.broadcast, False, sen._told(), o.rel, o.rel_valid, o.away, o.away_count, o.robots,
            o.robots_count,
        )  # fmt: skip
        w = c.world
        refs = st.refs
        score = (
            st._kinds, w.circles, w.segments, w.seg_range, c.offsets, c.nbr, c.nbr_cnt, c.desired_rel,
            st._dstar0, st._survivors, self._ref_min, refs.paths, refs.cums, c.goal_path, st._score_prm,
            st.score, st.dist_err, st._cp, st._pair, st._near,
        )  # fmt: skip
        book = (
            self._act, st.setup.scenario.controller.centroid == "coordinator", int(c.log_every), self._slots,
            (st.log, st.log_zeta, st.log_yaw, st.log_ref), c.links.fail_step, int(st._first_death),
            float(st._take), st._since, st.taken,
        )  # fmt: skip
        plant = (pl.position, pl.velocity, pl.yaw, st._p_old, st.path_len, ctrl.omega, pl.params)
        k, due = between_scans(
            st.step_index, float(sen.next_scan), int(c.n_steps), st.dt, plant, sense, law, score, book,
            observed,
        )
        st.step_index = int(k)
        if due:
            st._take_over()

"""A lidar run's steps, scans included, as compiled calls of the episode stepper.

In lidar mode (the simulated scan, the reactive law, the kinematic plant) a scan comes every
~18 control steps (5.5 Hz at dt = 0.01 s). A step between scans is the last scan moved by
odometry (``sensors.between_scans``), the law's batch part, the plant, the path length and the
scorer; a scan step first casts the rays, runs the perception and scores it
(``sensors.lidar_sensing.LidarSensing._scan``). Driven from Python one step at a time each of
these is a compiled call, and the Python around them (about 70 µs per step with numba's dispatch)
was a fifth of a lidar run; worse, it holds the GIL, so the slices of a batch on two threads
handed it to each other at every call (``simulation.runner``), which on a VM costs a wake-up of
the other core each time.

:func:`between_scans` runs up to :data:`MAX_SCANS` scan periods in one call: the same compiled
functions, called in the same order on the same tables as :meth:`EpisodeStepper.step
<omniform.simulation.stepper.EpisodeStepper.step>` and the sensing call them (:func:`_scan_step`
does ``LidarSensing._scan``'s numpy arithmetic element by element in its order), so every result
is the same to the last bit (``tests/simulation/test_stretch.py`` compares the two). The first
scan, which builds the perception, is Python's (``EpisodeStepper.observe``). A call returns after
``MAX_SCANS`` scans, when an episode ends (the progress bar), at the horizon, or after a step at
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
from omniform.perception.batch import LOST
from omniform.perception.lidar import beam_angles
from omniform.perception.pipeline import perceive_batch, scan_outputs
from omniform.planning import takeover as TK  # noqa: N812
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.plants import KinematicPlant, kinematic_step
from omniform.simulation.sensors import lidar_sensing as LS  # noqa: N812
from omniform.simulation.sensors.between_scans import after_scan, observe_between_scans
from omniform.simulation.sensors.lidar import NORMAL_TABLE, _scan_kernel
from omniform.simulation.sensors.lidar_sensing import LidarSensing
from omniform.simulation.sensors.quality import score_scan
from omniform.simulation.stepper import EpisodeStepper, add_path, centroids, keep_rows, score_batch

__all__ = ["Stretch", "between_scans"]

_SCAN_EPS = 1e-9  # LidarSensing.observe's tolerance on the scan time
#: scans per call of :func:`between_scans` at most: a call returns this often (about 1.5 s of
#: simulated time at 5.5 Hz) so that a split batch's slices can be called off between calls
MAX_SCANS = 8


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
def _motion(
    pos: np.ndarray, yaw: np.ndarray, scan_pos: np.ndarray, scan_yaw: np.ndarray, others_idx: np.ndarray,
    broadcast: bool, motion: np.ndarray, theirs: np.ndarray,
) -> None:
    """``LidarSensing._scan``'s odometry since the previous scan in the previous robot frame:
    motion (B, N, 3) dx, dy, dyaw of each robot and, with the broadcast, theirs (B, N, N − 1, 2)
    its teammates' displacements; element by element, in the order of its numpy expressions."""
    B, N = pos.shape[0], pos.shape[1]
    for b in range(B):
        for i in range(N):
            c = math.cos(scan_yaw[b, i])
            s = math.sin(scan_yaw[b, i])
            dx = pos[b, i, 0] - scan_pos[b, i, 0]
            dy = pos[b, i, 1] - scan_pos[b, i, 1]
            motion[b, i, 0] = c * dx + s * dy
            motion[b, i, 1] = -s * dx + c * dy
            motion[b, i, 2] = (yaw[b, i] - scan_yaw[b, i] + math.pi) % (2.0 * math.pi) - math.pi
            if broadcast and N > 1:
                for r in range(N - 1):
                    j = others_idx[i, r]
                    ex = pos[b, j, 0] - scan_pos[b, j, 0]
                    ey = pos[b, j, 1] - scan_pos[b, j, 1]
                    theirs[b, i, r, 0] = c * ex + s * ey
                    theirs[b, i, r, 1] = -s * ex + c * ey


@njit(cache=True, nogil=True, error_model="numpy")
def _cast(
    act: np.ndarray, pos: np.ndarray, yaw: np.ndarray, off: np.ndarray, seeds: np.ndarray, step: int,
    ray: tuple[Any, ...], ranges: np.ndarray,
) -> None:
    """``LidarSensing._cast`` (``sensors.lidar.scan``) of the active episodes into ``ranges``
    (B, N, beams), noise step ``step``; ``off`` (K, 2) this step's obstacle offsets; ``ray`` the
    world's tables, the beams' cosines and sines and the lidar's parameters."""
    kinds, circ, segs, sr, cos_t, sin_t, lid = ray
    mx, my, myaw, first, inc, rmin, rmax, shroud, noise, drop = lid
    B, N = pos.shape[0], pos.shape[1]
    K = kinds.shape[0]
    nb = 0
    for b in range(B):
        nb += 1 if act[b] else 0
    if nb == B:  # every episode: straight into ``ranges`` (an episode's scan is its own alone)
        oa = np.empty((B, K, 2))
        for b in range(B):
            for m in range(K):
                oa[b, m, 0] = off[m, 0]
                oa[b, m, 1] = off[m, 1]
        _scan_kernel(
            kinds, circ, segs, sr, oa, pos, yaw, cos_t, sin_t, mx, my, myaw, first, inc, rmin, rmax, shroud,
            noise, drop, seeds, np.uint64(step), NORMAL_TABLE, ranges,
        )
        return
    pa = np.empty((nb, N, 2))
    ya = np.empty((nb, N))
    oa = np.empty((nb, K, 2))
    sa = np.empty(nb, dtype=np.uint64)
    q = 0
    for b in range(B):
        if act[b]:
            pa[q] = pos[b]
            ya[q] = yaw[b]
            for m in range(K):
                oa[q, m, 0] = off[m, 0]
                oa[q, m, 1] = off[m, 1]
            sa[q] = seeds[b]
            q += 1
    res = np.empty((nb, N, ranges.shape[2]))
    _scan_kernel(
        kinds, circ, segs, sr, oa, pa, ya, cos_t, sin_t, mx, my, myaw, first, inc, rmin, rmax, shroud, noise,
        drop, sa, np.uint64(step), NORMAL_TABLE, res,
    )
    q = 0
    for b in range(B):
        if act[b]:
            ranges[b] = res[q]
            q += 1


@njit(cache=True, nogil=True, error_model="numpy")
def _scan_step(
    t: float, k: int, n_scans: int, act: np.ndarray, pos: np.ndarray, yaw: np.ndarray, offsets: np.ndarray,
    sc: tuple[Any, ...], sense: tuple[Any, ...],
) -> None:
    """``LidarSensing._scan`` at step k, time t, a scan after the first: the odometry since the
    previous scan, the ray cast, the perception (``FastPerception.update``), its outputs into the
    last-scan tables and its quality; ``sc``: :meth:`Stretch.scan_tables`; ``sense``:
    ``between_scans``'."""
    ray, seeds, ranges, motion, theirs, nm, perc, tabs, quality = sc
    (scan_rel, scan_vel, scan_pos, scan_t, scan_away, scan_count, others_idx, slot_track, slot_valid,
     order, robots_count, _compensate, broadcast) = sense[:13]  # fmt: skip
    matched, vel_gain, scan_fresh, scan_valid, away_static, scan_yaw, slot_ok = tabs
    _motion(pos, yaw, scan_pos, scan_yaw, others_idx, broadcast, motion, theirs)
    _cast(act, pos, yaw, offsets[k], seeds, n_scans, ray, ranges)
    (p_cos, p_sin, mx, my, cp, tp, op, n_tracks, prior, est, vel, states, misses, seen, pyaw, cluster,
     closest, n_obstacles, hyp, k_max, away_edge) = perc  # fmt: skip
    B, N = pos.shape[0], pos.shape[1]
    has_nm = broadcast and N > 1
    if has_nm:
        for b in range(B):
            for i in range(N):
                for r in range(N - 1):
                    nm[b, i, r, 0] = theirs[b, i, r, 0]
                    nm[b, i, r, 1] = theirs[b, i, r, 1]
    perceive_batch(
        ranges, p_cos, p_sin, mx, my, cp, tp, op, n_tracks, prior, est, vel, states, misses, seen, pyaw,
        motion, True, nm, has_nm, act, cluster, closest, n_obstacles, hyp,
    )
    rel, valid, away, count, edge = scan_outputs(est, states, n_tracks, k_max, LOST, closest, n_obstacles)
    away_edge[:] = edge
    cos_y = np.empty((B, N))
    sin_y = np.empty((B, N))
    for b in range(B):
        for i in range(N):
            cos_y[b, i] = math.cos(yaw[b, i])
            sin_y[b, i] = math.sin(yaw[b, i])
    after_scan(
        t, pos, yaw, cos_y, sin_y, act, rel, valid, away, count, edge, states, matched, vel_gain, scan_rel,
        scan_vel, scan_fresh, scan_valid, scan_away, scan_count, away_static, scan_pos, scan_yaw, scan_t,
        slot_track, slot_ok, slot_valid, order, robots_count,
    )
    nbr, false_err, q_counts, nb_sum, nb_max, truth_cp, score_range, min_range, ob_sum, ob_n, ob_max = quality
    score_scan(
        pos, act, nbr, slot_ok, slot_track, scan_rel, scan_valid, false_err, q_counts, nb_sum, nb_max,
        truth_cp, score_range, min_range, scan_away, scan_count, ob_sum, ob_n, ob_max,
    )


@njit(cache=True, nogil=True, error_model="numpy")
def between_scans(
    k: int, next_scan: float, n_steps: int, dt: float, plant: tuple[Any, ...], sense: tuple[Any, ...],
    law: tuple[Any, ...], score: tuple[Any, ...], book: tuple[Any, ...], observed: bool,
    scans: tuple[Any, ...],
) -> tuple[int, bool, float, int]:
    """Step the batch from step k, as ``EpisodeStepper.step`` would one step at a time, scans
    included, until ``max_scans`` more scans are due, an episode ends, the horizon ``n_steps`` or
    the end of every episode.

    Args:
        k: the current step; next_scan: the time of the next scan (s); dt: the time step (s).
        observed: step k was observed already (``EpisodeStepper.observe``: a scan step's scan,
            observation and log row); its control, plant and score follow here.
        scans: (scan tables (:meth:`Stretch.scan_tables`), the scan period (s), the scans so far,
            max_scans).
        plant: (position, velocity, yaw, p_old, path_len, omega, params): the kinematic plant's
            tables (B, N, ...), the stepper's previous positions and path lengths, the law's ω
            commands and the plant's parameter vector;
        sense: ``observe_between_scans``' arguments after ``act``;
        law: ``ReactiveController.step_args``: ``step_batch``'s arguments before ``active`` (the
            position and the centroid table (B, 2) first), between it and ``step`` (the law's state
            and its u (B, N, 2) commands first and third) and after ``step``;
        score: ``stepper.score_batch``'s arguments from ``kinds`` on, ``offsets`` (n_steps + 1, K, 2) whole in
            place of one step's, ``ref_min`` (B,) work space in place of the values;
        book: (act (B,) work space, coordinator, log_every, slots (L,), logs (log, log_zeta,
            log_yaw, log_ref), fail_step, first_death, take, since (B,), taken (B, 3)).

    Returns:
        (the step reached, whether the planner is due to take over there, the time of the next
        scan, the scans so far).
    """
    pos, vel, yaw, p_old, path_len, omega, plant_prm = plant
    a, b, c = law
    state, u = b[0], b[2]
    (kinds, circles, segs, seg_range, offsets, nbr, nbr_cnt, desired_rel, dstar0, survivors, ref_min,
     paths, cums, goal_path, prm, sc, dist_err, cp, pair, near) = score  # fmt: skip
    act, coordinator, log_every, slots, logs, fail_step, first_death, take, since, taken = book
    due = np.zeros(act.shape[0], dtype=np.bool_)
    tables, period, n_scans, max_scans = scans
    scanned = 0
    started = -1
    while k < n_steps:
        running = 0
        for e in range(sc.shape[0]):
            act[e] = sc[e, S.M_STATUS] == S.ST_RUNNING
            running += 1 if act[e] else 0
        started = running if started < 0 else started
        t = k * dt
        if running == 0 or running < started:  # an episode ended: the caller reports it
            break
        if t >= next_scan - _SCAN_EPS and not observed:
            if scanned >= max_scans:
                break
            _scan_step(t, k, n_scans, act, pos, yaw, offsets, tables, sense)
            n_scans += 1
            scanned += 1
            while next_scan <= t + _SCAN_EPS:
                next_scan += period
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
        score_batch(
            k, pos, p_old, kinds, circles, segs, seg_range, offsets[k], nbr, nbr_cnt, desired_rel, dstar0,
            survivors, ref_min, paths, cums, goal_path, prm, sc, dist_err, cp, pair, near,
        )
        if take < math.inf and k < n_steps:
            for e in range(sc.shape[0]):
                act[e] = sc[e, S.M_STATUS] == S.ST_RUNNING
            if TK.due(k * dt, act, sc, since, taken, take, due):
                return k, True, next_scan, n_scans
    return k, False, next_scan, n_scans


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
        self._ray: tuple[Any, ...] | None = None
        self._work: tuple[np.ndarray, ...] = ()

    @staticmethod
    def applies(stepper: EpisodeStepper) -> bool:
        """Whether :func:`between_scans` steps exactly as the stepper's parts would."""
        return (
            type(stepper.sensing) is LidarSensing and stepper.sensing.relay is None
            and type(stepper.controller) is ReactiveController and type(stepper.plant) is KinematicPlant
            and stepper._payload is None and stepper.plant.contact is None
        )  # fmt: skip

    def advance(self) -> None:
        """Step on (:func:`between_scans`) from the current step; the first scan, which builds the
        perception, from Python (``EpisodeStepper.observe``)."""
        st = self.st
        sen = st.sensing
        observed = st.t >= sen.next_scan - _SCAN_EPS and sen.perception is None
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
            sen.broadcast, False, sen._told(), sen.away_static, o.rel, o.rel_valid, o.away, o.away_count,
            o.robots, o.robots_count,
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
        scans = (self.scan_tables(), float(sen.cfg.period), int(sen.n_scans), MAX_SCANS)
        k, due, next_scan, n_scans = between_scans(
            st.step_index, float(sen.next_scan), int(c.n_steps), st.dt, plant, sense, law, score, book,
            observed, scans,
        )
        st.step_index = int(k)
        sen.next_scan = float(next_scan)
        sen.n_scans = int(n_scans)
        if due:
            st._take_over()

    def scan_tables(self) -> tuple[Any, ...]:
        """The tables of a scan step (:func:`_scan_step`): the ray caster's world and lidar, the
        noise seeds, the scan, the odometry work space, the perception's tracks
        (``FastPerception``), the last-scan tables and the quality accumulators of the sensing."""
        st = self.st
        sen = st.sensing
        per = sen.perception
        assert per is not None
        b, n = st.setup.episodes, st.setup.robots
        lid = sen.cfg
        w = st.setup.compiled.world
        if self._ray is None:
            ang = beam_angles(lid)
            self._ray = (
                np.ascontiguousarray(w.kinds, dtype=np.int64),
                np.ascontiguousarray(w.circles, dtype=np.float64).reshape(-1, 3),
                np.ascontiguousarray(w.segments, dtype=np.float64).reshape(-1, 4),
                np.ascontiguousarray(w.seg_range, dtype=np.int64).reshape(-1, 2), np.cos(ang), np.sin(ang),
                (float(lid.mount_offset[0]), float(lid.mount_offset[1]), float(lid.mount_yaw),
                 float(lid.first_angle), float(lid.angle_increment), float(lid.min_range),
                 float(lid.max_range), float(lid.shroud_radius), float(lid.noise_sd_rel), float(lid.dropout)),
            )  # fmt: skip
            t = per.prior.shape[2]
            self._work = (np.zeros((b, n, 3)), np.zeros((b, n, max(n - 1, 0), 2)), np.zeros((b, n, t, 2)))
        mx, my = (float(v) for v in per.cfg.mount_offset)
        perc = (
            per._cos, per._sin, mx, my, per._cp, per._tp, per._op, per.n_tracks, per.prior, per.est, per.vel,
            per.states, per.misses, per.seen, per.yaw, per.cluster, per.closest, per.n_obstacles, per.hyp,
            per.max_neighbours, per.away_edge,
        )  # fmt: skip
        tabs = (
            LS._MATCHED, float(sen.vel_gain), sen.scan_fresh, sen.scan_valid, sen.away_static, sen.scan_yaw,
            sen.slot_ok,
        )
        truth_cp = st._cp if w.n_obstacles else LS._NO_CLOSEST
        quality = (
            sen._nbr, LS.FALSE_NEIGHBOUR_ERROR, sen.q_counts, sen.q_nb_sum, sen.q_nb_max, truth_cp,
            float(sen.score_range), float(lid.min_range), sen.q_ob_sum, sen.q_ob_n, sen.q_ob_max,
        )  # fmt: skip
        motion, theirs, nm = self._work
        return (self._ray, sen.seeds, sen.ranges, motion, theirs, nm, perc, tabs, quality)

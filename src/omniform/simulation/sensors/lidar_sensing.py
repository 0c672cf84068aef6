"""Lidar sensing for the stepped engine (``sensing.mode: lidar``).

Every robot carries the simulated lidar of :mod:`omniform.simulation.sensors.lidar`: at the scan
rate the whole batch is scanned at once (the other robots' shrouds are in the world, so robots
occlude each other), every scan goes through the perception of :mod:`omniform.perception`
(:class:`~omniform.perception.batch.FastPerception`), and the result becomes each robot's
:class:`~omniform.core.types.Observation`:

* ``rel``: the graph neighbours' tracked centres, rotated from the robot frame by its heading;
  ``rel_valid`` False while a neighbour is LOST;
* ``robots``: every other robot the robot tracks (so robot–robot avoidance sees teammates);
* ``away``: robot − closest point of every obstacle cluster (teammates are never obstacles once
  tracked), nearest first.

Between scans the controller keeps the last scan. With ``perception.compensate_motion`` (default)
every vector of it is moved by the robot's own odometry since the scan (p_i − q and p_j − p_i
change with the robot's own motion; with ``broadcast_motion`` the teammates' by theirs); an
obstacle's closest point as the half-plane it stands for (``perception.obstacles.moved_away``:
the gap to a wall, not to a point of it that the robot slides past). With
``perception.neighbour_velocity_gain`` > 0 the neighbours are also extrapolated with their
velocity from consecutive scans; it is off by default because the estimate lags the actuator's
accelerations and, amplified by c_f, drove thesis-numerical into a limit cycle around the goal
(stalled) where own-motion compensation alone succeeds — while it rescues the 0.8 m square
formations (exp1/exp2) whose formation loop is too fast for 5.5 Hz (docs/perception.md).
Each robot's trackers follow every other robot; the odometry of its own motion between
scans is passed to them.

Perception quality is scored against ground truth at every scan and added to the run summary
(:meth:`LidarSensing.episode_extras`): see docs/perception.md, "Quality in the run summary".
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omniform.config.sensing import SensingConfig
from omniform.control.reference import squeezes
from omniform.core.types import Observation
from omniform.perception import FastPerception, LidarConfig, NeighbourState, ObstacleParams, TrackerParams
from omniform.simulation.sensors.between_scans import after_scan, observe_between_scans
from omniform.simulation.sensors.lidar import scan
from omniform.simulation.sensors.quality import score_scan
from omniform.simulation.sensors.relay import OdometryRelay

__all__ = ["FALSE_NEIGHBOUR_ERROR", "LidarSensing", "lidar_config"]

#: A valid neighbour estimate farther than this (m) from the true neighbour is a false detection.
FALSE_NEIGHBOUR_ERROR = 0.25
#: Obstacles are scored within this multiple of ``controller.safe_distance`` (where eq. 3.7 acts).
SCORE_RANGE_FACTOR = 2.0
#: track states seen this scan
_MATCHED = np.array([int(NeighbourState.TRACKED), int(NeighbourState.RECOVERED)], dtype=np.int64)
_SEED_TAG = 0x6C69646172  # keeps the lidar noise stream apart from the start draws of the same seed
_NO_TOLD = np.zeros((1, 1, 1, 2))
_NO_CLOSEST = np.zeros((1, 1, 0, 3))  # no true closest point to score against (a world without obstacles)


def lidar_config(sensing: SensingConfig) -> LidarConfig:
    """The :class:`LidarConfig` of a scenario's ``sensing.lidar`` section."""
    c = sensing.lidar
    return LidarConfig(
        beams=int(c.beams), fov=float(c.fov), min_range=float(c.min_range), max_range=float(c.max_range),
        rate_hz=float(c.rate_hz), noise_sd_rel=float(c.noise_sd_rel), dropout=float(c.dropout),
        shroud_radius=float(c.shroud_radius), mount_yaw=float(c.mount_yaw),
        mount_offset=(float(c.mount_offset[0]), float(c.mount_offset[1])),
    )


class LidarSensing:
    """The ``lidar`` sensing part of the stepped engine (see the module docstring).

    Args:
        setup: a :class:`omniform.core.types.Setup` (scenario, compiled arrays, starts, seeds).
    """

    def __init__(self, setup: Any):
        s = setup.scenario
        c = setup.compiled
        self.compiled = c
        self.sensing: SensingConfig = s.sensing
        self.cfg = lidar_config(s.sensing)
        pc = s.sensing.perception
        self.B, self.N = int(setup.episodes), int(setup.robots)
        B, N = self.B, self.N
        self.others = [[j for j in range(N) if j != i] for i in range(N)]
        self.others_idx = np.array(self.others, dtype=np.int64).reshape(N, max(N - 1, 0))
        # the start prediction is trusted only if the placement error (3 sd of a relative offset)
        # stays inside its gate; otherwise a teammate not seen yet is identified by its motion only
        spread = 3.0 * np.sqrt(2.0) * float(s.robots.start_noise_sd)
        use_prior = pc.start_prior != "none" and spread <= float(pc.acquire_gate)
        # a squeezing formation (planning.squeeze) leaves the designed shape the prior predicts
        # (narrow-gate turned with it: 9/10, 31-153 false neighbours per episode; without: 10/10, 0-9)
        use_prior = use_prior and not squeezes(c.ref_path)
        self.tracker_params = TrackerParams(
            shroud_radius=self.cfg.shroud_radius, gate=float(pc.gate), recover_gate=float(pc.recover_gate),
            acquire_gate=float(pc.acquire_gate) if use_prior else 0.0, lost_after=int(pc.lost_after),
            odometry_gain=float(pc.odometry_gain), identify_gate=float(pc.identify_gate),
            identify_distance=float(pc.identify_distance),
        )
        self.obstacle_params = ObstacleParams(fit_range=float(pc.fit_range))
        self.max_obstacles = int(pc.max_obstacles)
        # obstacle errors are scored where the avoidance law acts (twice its radius, eq. 3.7)
        self.score_range = min(SCORE_RANGE_FACTOR * float(s.controller.safe_distance), self.cfg.max_range)
        self.start_prior = c.start if pc.start_prior == "start" else c.desired
        self.compensate = bool(pc.compensate_motion)
        self.broadcast = bool(pc.broadcast_motion)
        self.relay = self._relay(setup)
        self.vel_gain = float(pc.neighbour_velocity_gain)
        base = s.sensing.lidar.noise_seed
        seeds = (
            [int(x) for x in setup.seeds] if base is None
            else [int(base) + setup.first_episode + b for b in range(B)]
        )
        self.seeds = np.array([(x ^ _SEED_TAG) & 0x7FFFFFFFFFFFFFFF for x in seeds], dtype=np.uint64)
        # graph-neighbour slot k of robot i → its track row among "every other robot"
        nbr, cnt = c.nbr, c.nbr_cnt
        self.slot_track = np.zeros(nbr.shape, dtype=np.int64)
        for i in range(N):
            for k in range(int(cnt[i])):
                j = int(nbr[i, k])
                self.slot_track[i, k] = j if j < i else j - 1
        self.slot_ok = np.arange(nbr.shape[1])[None, :] < cnt[:, None]  # (N, K)
        self.obs = Observation.empty(B, N, nbr.shape[1], self.max_obstacles, N - 1)
        # the scan's cluster-edge rows of away (the filter takes them as static); held between scans
        self.away_static = np.zeros(self.obs.away.shape[:3], dtype=np.bool_)
        self.obs.away_static = self.away_static
        self.perception: FastPerception | None = None
        self.n_scans = 0
        self.next_scan = 0.0
        self.ranges = np.full((B, N, self.cfg.beams), np.inf)
        # the last scan, world-aligned, and where / when it was taken
        T = max(N - 1, 1)
        self.scan_rel = np.zeros((B, N, T, 2))
        self.scan_vel = np.zeros((B, N, T, 2))  # tracked neighbour velocity (world, m/s)
        self.scan_fresh = np.zeros((B, N, T), dtype=np.bool_)  # matched in that scan
        self.scan_t = np.zeros(B)
        self.scan_valid = np.zeros((B, N, T), dtype=np.bool_)
        self.scan_away = np.zeros((B, N, self.max_obstacles, 2))
        self.scan_count = np.zeros((B, N), dtype=np.int64)
        self.scan_pos = np.zeros((B, N, 2))
        self.scan_yaw = np.zeros((B, N))
        self.slot_valid = np.zeros((B, N, nbr.shape[1]), dtype=np.bool_)
        self.robot_order = np.zeros((B, N, T), dtype=np.int64)
        self.robot_count = np.zeros((B, N), dtype=np.int64)
        # perception quality accumulators per episode (``sensors.quality.score_scan``): neighbour
        # samples, missed, false, good samples, robot-scans; error sums and maxima
        self.q_counts = np.zeros((B, 5), dtype=np.int64)
        self.q_nb_sum = np.zeros(B)
        self.q_nb_max = np.zeros(B)
        self.q_ob_sum = np.zeros(B)
        self.q_ob_max = np.zeros(B)
        self.q_ob_n = np.zeros(B, dtype=np.int64)
        self._nbr = np.ascontiguousarray(np.where(self.slot_ok, c.nbr, 0), dtype=np.int64)

    def _relay(self, setup: Any) -> OdometryRelay | None:
        """With a ``comms`` section the broadcast odometry is a lossy, late message like the others
        (``sensors.relay``); None without one (or without the broadcast)."""
        lk = setup.compiled.links
        if not (self.broadcast and self.N > 1 and lk.enabled):
            return None
        return OdometryRelay(self.B, self.others_idx, lk.params, lk.fail_step, setup.seeds)

    # --- scanning ------------------------------------------------------------------------------

    def _scan(self, truth: Any, told: np.ndarray | None) -> None:
        act = np.asarray(truth.active, dtype=bool)
        pos = np.asarray(truth.position, dtype=np.float64)
        yaw = np.asarray(truth.yaw, dtype=np.float64)
        theirs: np.ndarray | None = None
        if self.perception is None:
            self.perception = FastPerception(
                self.B, self.others, self.compiled.desired, self.cfg, headings=yaw,
                max_obstacles=self.max_obstacles, tracker_params=self.tracker_params,
                obstacle_params=self.obstacle_params, start=self.start_prior,
            )
            motion = None
        else:
            # odometry since the previous scan, in the previous robot frame
            d = pos - self.scan_pos
            c, s = np.cos(self.scan_yaw), np.sin(self.scan_yaw)
            dyaw = (yaw - self.scan_yaw + np.pi) % (2.0 * np.pi) - np.pi
            motion = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], dyaw], axis=-1)
            if self.broadcast and self.N > 1:
                # the teammates' broadcast odometry also moves the trackers' predictions and the
                # stale estimates of occluded (LOST) teammates; without it an occluded teammate is
                # looked for where it was, and re-acquired on whatever small cluster lies there —
                # in hexagon-field the partly hidden arc of the obstacle inside the hexagon
                # (B, N, N-1, 2) world: exact, or as the relay heard it (comms)
                dj = d[:, self.others_idx] if told is None else told
                cj, sj = c[..., None], s[..., None]
                theirs = np.stack(
                    [cj * dj[..., 0] + sj * dj[..., 1], -sj * dj[..., 0] + cj * dj[..., 1]], axis=-1
                )
        idx = np.flatnonzero(act)
        if idx.size:
            self.ranges[idx] = self._cast(truth, idx)
        self.n_scans += 1
        rel, valid, away, count = self.perception.update(self.ranges, motion, act, neighbour_motion=theirs)
        # the scan into the last-scan tables, world-aligned, and what only changes at a scan:
        # graph-slot validity and the valid-first teammate order (one compiled call)
        after_scan(
            float(truth.t), pos, yaw, np.cos(yaw), np.sin(yaw), act, rel, valid, away, count,
            self.perception.away_edge, self.perception.states, _MATCHED, self.vel_gain,
            self.scan_rel, self.scan_vel, self.scan_fresh, self.scan_valid, self.scan_away, self.scan_count,
            self.away_static, self.scan_pos, self.scan_yaw, self.scan_t, self.slot_track, self.slot_ok,
            self.slot_valid, self.robot_order, self.robot_count,
        )  # fmt: skip
        self._score(truth, act)

    def _cast(self, truth: Any, idx: np.ndarray) -> np.ndarray:
        """(len(idx), N, beams) scans of the episodes ``idx`` at the true poses, noise drawn from
        ``self.seeds[idx]`` and the scan counter: the 2D ray caster of
        :mod:`omniform.simulation.sensors.lidar` (the MuJoCo backend overrides this to cast its rays
        in the physics world)."""
        w = self.compiled.world
        pos = np.asarray(truth.position, dtype=np.float64)[idx]
        yaw = np.asarray(truth.yaw, dtype=np.float64)[idx]
        off = np.asarray(truth.offsets, dtype=np.float64) if w.n_obstacles else None
        return scan(
            w.kinds, w.circles, w.segments, w.seg_range, pos, yaw, offsets=off, cfg=self.cfg,
            seeds=self.seeds[idx], step=self.n_scans,
        )

    def _score(self, truth: Any, act: np.ndarray) -> None:
        """Perception quality of this scan against ground truth (episodes in ``act``)."""
        w = self.compiled.world
        closest = np.asarray(truth.closest, dtype=np.float64) if w.n_obstacles else _NO_CLOSEST
        score_scan(
            np.asarray(truth.position, dtype=np.float64), act, self._nbr, self.slot_ok, self.slot_track,
            self.scan_rel, self.scan_valid, FALSE_NEIGHBOUR_ERROR, self.q_counts, self.q_nb_sum,
            self.q_nb_max, closest, self.score_range, self.cfg.min_range, self.scan_away, self.scan_count,
            self.q_ob_sum, self.q_ob_n, self.q_ob_max,
        )  # fmt: skip

    # --- the Sensing protocol -------------------------------------------------------------------

    def observe(self, truth: Any) -> Any:
        at_scan = truth.t >= self.next_scan - 1e-9
        told = None
        if self.relay is not None:
            told = self.relay.step(truth.step, truth.position, truth.active, at_scan)
        if at_scan:
            self._scan(truth, told)
            if told is not None:
                told[...] = 0.0  # nothing moved since the scan just taken
            while self.next_scan <= truth.t + 1e-9:
                self.next_scan += self.cfg.period
        o = self.obs
        # the last scan moved by the odometry since it: the robot's own displacement (p_i − q and
        # p_j − p_i change with it) and, with broadcast_motion, each teammate's displacement told
        # over the network — without it the formation loop runs on positions up to one scan period
        # old, which oscillates at the thesis' gains (c_f d_i T ≫ 1 at 5.5 Hz); one compiled call
        observe_between_scans(
            float(truth.t), np.ascontiguousarray(truth.position, dtype=np.float64),
            np.ascontiguousarray(truth.active, dtype=np.bool_), self.scan_rel, self.scan_vel,
            self.scan_pos, self.scan_t, self.scan_away, self.scan_count, self.others_idx,
            self.slot_track, self.slot_valid, self.robot_order, self.robot_count, self.compensate,
            self.broadcast, self.relay is not None, self._told(), self.away_static, o.rel, o.rel_valid,
            o.away, o.away_count, o.robots, o.robots_count,
        )
        return o

    def _told(self) -> np.ndarray:
        """The relay's told displacements (B, N, T, 2), or an empty table without a relay."""
        return self.relay.told if self.relay is not None else _NO_TOLD

    def episode_extras(self, b: int) -> dict[str, Any]:
        """Perception quality of episode b (lengths in m, counts in robot-neighbour scan samples)
        and, with the broadcast odometry under ``comms``, its message counters."""
        total, missed, false, n_nb, scans = (int(x) for x in self.q_counts[b])
        n_ob = int(self.q_ob_n[b])
        relay = {} if self.relay is None else self.relay.episode_extras(b)
        return {
            **relay,
            "lidar_scans": scans,
            "neighbour_error_mean": float(self.q_nb_sum[b] / n_nb) if n_nb else None,
            "neighbour_error_max": float(self.q_nb_max[b]) if n_nb else None,
            "neighbour_samples": total,
            "missed_neighbours": missed,
            "false_neighbours": false,
            "obstacle_error_mean": float(self.q_ob_sum[b] / n_ob) if n_ob else None,
            "obstacle_error_max": float(self.q_ob_max[b]) if n_ob else None,
        }


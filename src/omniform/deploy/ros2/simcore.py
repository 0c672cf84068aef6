"""The bridge's simulation, free of ROS: robots under velocity commands, lidar scans, ground-truth scores.

The ROS 2 bridge node (:mod:`omniform.deploy.ros2.bridge_node`) owns one :class:`SimCore`, feeds it
each robot's latest ``cmd_vel`` and publishes what it returns. Everything here is plain numpy so the
same stepping and scoring is tested without DDS.

Per physics step of ``dt`` (the scenario's ``sim.dt``): a command older than ``cmd_timeout`` counts as
zero (what a base driver's safety timeout does when its controller dies), the body-frame command is
rotated into the world frame, shaped by the actuator model (:func:`omniform.models.actuator.actuate`,
thesis §4.2.2) and integrated with explicit Euler, exactly like the batch kernel. Scores follow the
kernel's rules (SPEC §5): collision when a body disc overlaps an obstacle or another body (or a
point robot jumps a wall), success when the centroid stays within ``goal.tolerance`` of the final
goal for ``settle_time`` with the formation error within ``formation_tolerance``, stalled when the
progress along the reference stops improving for ``stall_time``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from omniform.config import Scenario
from omniform.control.dwa_controller import goal_progress
from omniform.control.params import waypoint_radius
from omniform.control.reference import cumulative_length, path_point
from omniform.models.actuator import actuate
from omniform.perception.lidar import LidarConfig, episode_seeds, scan
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.scoring import goal_waypoints
from omniform.simulation.starts import draw_starts, episode_seed
from omniform.world.geometry import KIND_SEGMENT, closest_points, segments_cross
from omniform.world.world import World

__all__ = ["SimCore", "SimScore", "SimSettings"]

LOOKAHEAD = 1.0  # m; the reference advances while the centroid is this close (as in the kernel)


@dataclass(frozen=True)
class SimSettings:
    """Bridge simulation settings.

    Attributes:
        lidar: the simulated lidar (RPLidar A1 defaults, 5.5 Hz).
        odom_rate: odometry (and TF) publication rate in Hz; default 50.
        cmd_timeout: a robot whose last ``cmd_vel`` is older than this (s, sim time) brakes to zero;
            default 0.5.
        seed: episode seed (start noise, lidar noise); default the scenario's ``sim.seed``.
        t_max: horizon in s; default the scenario's ``sim.t_max``.
        yaw0: initial heading of every robot in rad; default 0.
    """

    lidar: LidarConfig = field(default_factory=LidarConfig)
    odom_rate: float = 50.0
    cmd_timeout: float = 0.5
    seed: int | None = None
    t_max: float | None = None
    yaw0: float = 0.0


@dataclass
class SimScore:
    """Ground-truth metrics of the run so far (SPEC §5, kernel semantics)."""

    status: str = "running"  # running | success | collision | timeout | stalled | formation | waypoint
    time_to_goal: float | None = None
    min_clearance: float = math.inf
    min_separation: float = math.inf
    ef_sumsq: float = 0.0
    ef_max: float = 0.0
    ef_final: float = 0.0
    samples: int = 0
    end_time: float = 0.0
    failure_position: list[float] | None = None
    collided_robots: list[int] = field(default_factory=list)


class SimCore:
    """N robots of one scenario episode, stepped in simulated time.

    Args:
        scenario: a validated scenario.
        settings: bridge settings.

    Attributes:
        p: (N, 2) positions in the world frame (m); ``yaw`` (N,) headings (rad);
        v: (N, 2) applied world-frame velocities (m/s); ``omega`` (N,) yaw rates (rad/s).
    """

    def __init__(self, scenario: Scenario, settings: SimSettings | None = None):
        self.scenario = scenario
        self.settings = SimSettings() if settings is None else settings
        s = scenario
        self.n = s.n_robots
        self.dt = float(s.sim.dt)
        self.t_max = float(s.sim.t_max if self.settings.t_max is None else self.settings.t_max)
        self.seed = episode_seed(int(s.sim.seed if self.settings.seed is None else self.settings.seed), 0)
        self.world = World.from_obstacles([o.model_dump(by_alias=True) for o in s.world.obstacles])
        self.desired = s.formation.position_array()
        self.edges = s.formation.edge_array()
        self.radius = float(s.robots.radius)
        start = np.asarray(s.robots.start, dtype=np.float64)
        p0, _ = draw_starts(
            start,
            float(s.robots.start_noise_sd),
            self.radius,
            self.world,
            self._offsets(0.0),
            [self.seed],
            int(s.robots.max_start_redraws),
        )
        self.p = p0[0].copy()
        self.p_old = self.p.copy()
        self.yaw = np.full(self.n, float(self.settings.yaw0))
        self.v = np.zeros((self.n, 2))
        self.omega = np.zeros(self.n)
        self.cmd = np.zeros((self.n, 3))  # body-frame vx, vy, wz
        self.cmd_time = np.full(self.n, -math.inf)
        self.path_length = np.zeros(self.n)
        self.step_count = 0
        self.scan_count = 0
        self.lidar_seeds = episode_seeds(np.random.default_rng(self.seed), 1)
        self.ref_path = np.asarray(s.goal.points, dtype=np.float64).reshape(-1, 2)
        self.ref_cum = cumulative_length(self.ref_path)
        self.ref_s = 0.0
        self.score = SimScore()
        self._since = -1.0
        self._best = math.inf
        self._best_t = 0.0
        self._dstar0 = np.hypot(*(self.desired - self.desired[0]).T)
        self._dist_err = np.zeros((self.n, 2))
        # waypoint goals, with the engines' own scorer (simulation/scoring.py) on a score vector of
        # which only the waypoint entries are used: the deviation from the polyline (start centroid
        # → waypoints) and the closest approach to each waypoint so far
        self.waypoints = goal_waypoints(s.goal.waypoints)
        self._wp_sc = np.zeros(S.score_size(len(self.waypoints)))
        self._wp_sc[S.N_SCORE :] = np.inf
        self._wp_sc[S.S_START_X], self._wp_sc[S.S_START_Y] = self.p.mean(axis=0)
        self._wp_radius = waypoint_radius(float(s.goal.tolerance))
        self._score_step()

    @property
    def t(self) -> float:
        """Simulated time in s."""
        return self.step_count * self.dt

    @property
    def done(self) -> bool:
        return self.score.status != "running"

    def _offsets(self, t: float) -> np.ndarray:
        return self.world.offsets(np.array([t]))[0]

    def obstacle_offsets(self) -> np.ndarray:
        """(K, 2) displacement of every obstacle now."""
        return self._offsets(self.t)

    def set_command(self, robot: int, vx: float, vy: float, wz: float, t: float | None = None) -> None:
        """Robot ``robot``'s latest ``cmd_vel`` (body frame, m/s and rad/s), received at sim time ``t``."""
        self.cmd[robot] = (vx, vy, wz)
        self.cmd_time[robot] = self.t if t is None else t

    def scan(self) -> np.ndarray:
        """(N, beams) ranges of every robot's lidar now (other robots' shrouds included)."""
        out = scan(
            self.world.kinds,
            self.world.circles,
            self.world.segments,
            self.world.seg_range,
            self.p[None],
            headings=self.yaw[None],
            offsets=self.obstacle_offsets(),
            cfg=self.settings.lidar,
            seeds=self.lidar_seeds,
            step=self.scan_count,
        )
        self.scan_count += 1
        return out[0]

    def step(self) -> None:
        """Advance one physics step ``dt`` and score it."""
        if self.done:
            return
        a = self.scenario.actuator
        dt = self.dt
        for i in range(self.n):
            fresh = self.t - self.cmd_time[i] <= self.settings.cmd_timeout
            bx, by, wz = self.cmd[i] if fresh else (0.0, 0.0, 0.0)
            c, s_ = math.cos(self.yaw[i]), math.sin(self.yaw[i])
            ux, uy = c * bx - s_ * by, s_ * bx + c * by
            self.v[i] = actuate(
                ux,
                uy,
                self.v[i, 0],
                self.v[i, 1],
                dt,
                bool(a.enabled),
                float(a.deadzone),
                float(a.min_speed),
                float(a.max_speed),
                float(a.max_accel),
                float(a.s_curve_width),
            )
            self.omega[i] = wz
        self.p_old[:] = self.p
        self.p += self.v * dt
        self.yaw = (self.yaw + self.omega * dt + math.pi) % (2 * math.pi) - math.pi
        self.path_length += np.hypot(self.v[:, 0], self.v[:, 1]) * dt
        self.step_count += 1
        self._advance_reference()
        self._score_step()

    def _advance_reference(self) -> None:
        # the bridge keeps its own copy of the centroid reference (the agents keep theirs) so that
        # waypoint goals are scored like the engines: success only once the reference reached the end
        total = float(self.ref_cum[-1])
        c = self.p.mean(axis=0)
        if self.scenario.controller.type == "dwa":
            # DWA follows no timed reference: its progress is the centroid's along the goal polyline,
            # as the stepped engine scores it (a reference moving at goal.speed would be left behind
            # by a DWA driving at its maximum speed and freeze)
            tol = float(self.scenario.goal.tolerance)
            self.ref_s = goal_progress(self.ref_path, self.ref_cum, float(c[0]), float(c[1]), self.ref_s, tol)
            return
        rx, ry = path_point(self.ref_path, self.ref_cum, self.ref_s)
        if self.ref_s < total and (c[0] - rx) ** 2 + (c[1] - ry) ** 2 < LOOKAHEAD**2:
            self.ref_s = min(total, self.ref_s + float(self.scenario.goal.speed) * self.dt)

    def formation_error(self) -> float:
        """e_f = sqrt(mean over edges ‖(p_j − p_i) − (p*_j − p*_i)‖²) now (SPEC §5)."""
        e = self.edges
        dev = (self.p[e[:, 1]] - self.p[e[:, 0]]) - (self.desired[e[:, 1]] - self.desired[e[:, 0]])
        return float(np.sqrt(np.mean(np.sum(dev**2, axis=1))))

    def _score_step(self) -> None:
        sc = self.score
        t = self.t
        w = self.world
        hit: set[int] = set()
        if w.n_obstacles:
            _, d = closest_points(w, self.p, self.obstacle_offsets())
            clear = d - self.radius
            sc.min_clearance = min(sc.min_clearance, float(clear.min()))
            hit.update(int(i) for i in np.flatnonzero((clear < 0).any(axis=1)))
            if self.step_count > 0:
                off = self.obstacle_offsets()
                for k in np.flatnonzero(w.kinds == KIND_SEGMENT):
                    x0, y0, x1, y1 = w.segments[w.seg_range[k, 0]]
                    ox, oy = off[k]
                    for i in range(self.n):
                        if segments_cross(
                            self.p_old[i, 0],
                            self.p_old[i, 1],
                            self.p[i, 0],
                            self.p[i, 1],
                            x0 + ox,
                            y0 + oy,
                            x1 + ox,
                            y1 + oy,
                        ):
                            hit.add(i)
                            sc.min_clearance = min(sc.min_clearance, -self.radius)
        diff = self.p[:, None, :] - self.p[None, :, :]
        sep = np.hypot(diff[..., 0], diff[..., 1])
        iu = np.triu_indices(self.n, 1)
        sc.min_separation = min(sc.min_separation, float(sep[iu].min()))
        if self.radius > 0:
            for a, b in zip(*iu, strict=True):
                if sep[a, b] < 2 * self.radius:
                    hit.update((int(a), int(b)))
        ef = self.formation_error()
        sc.ef_final = ef
        sc.ef_sumsq += ef * ef
        sc.ef_max = max(sc.ef_max, ef)
        sc.samples += 1
        err = np.abs(sep[0] - self._dstar0)
        self._dist_err[:, 0] += err
        self._dist_err[:, 1] += err * err
        sc.end_time = t
        c = self.p.mean(axis=0)
        if len(self.waypoints):
            S.track_waypoints(False, float(c[0]), float(c[1]), self.waypoints, self._wp_sc)
        if hit:
            self._finish("collision", c)
            sc.collided_robots = sorted(hit)
            return
        s = self.scenario
        goal = self.ref_path[-1]
        total = float(self.ref_cum[-1])
        in_goal = float(np.hypot(*(c - goal))) <= s.goal.tolerance and self.ref_s >= total - 1e-9
        if in_goal:
            if self._since < 0:
                self._since = t
            if t - self._since >= s.success.settle_time - 1e-12 and ef <= s.success.formation_tolerance:
                if self.waypoints_missed():
                    # at the goal, but a waypoint on the way was never reached: the path was not driven
                    self._finish("waypoint", c)
                    return
                sc.status = "success"
                sc.time_to_goal = self._since
                return
        else:
            self._since = -1.0
        rx, ry = path_point(self.ref_path, self.ref_cum, self.ref_s)
        progress = (total - self.ref_s) + math.hypot(c[0] - rx, c[1] - ry)
        if progress < self._best - s.success.stall_progress:
            self._best = progress
            self._best_t = t
        elif not in_goal and t - self._best_t > s.success.stall_time:
            self._finish("stalled", c)
            return
        if t >= self.t_max - 1e-9:
            settled = self._since >= 0 and t - self._since >= s.success.settle_time - 1e-12
            self._finish("formation" if settled else "timeout", c)

    def _finish(self, status: str, centroid: np.ndarray) -> None:
        self.score.status = status
        self.score.failure_position = [float(centroid[0]), float(centroid[1])]

    def stop(self, reason: str = "timeout") -> None:
        """End the run early (e.g. Ctrl-C) with the given failure cause."""
        if not self.done:
            self._finish(reason, self.p.mean(axis=0))

    def waypoints_missed(self) -> int:
        """Intermediate waypoints (all but the last) the centroid never came within the waypoint
        radius of (:func:`omniform.control.params.waypoint_radius`)."""
        return S.waypoints_missed(self._wp_sc, len(self.waypoints), self._wp_radius)

    def result(self) -> dict[str, object]:
        """The SPEC §4 per-episode result object (episode 0)."""
        sc = self.score
        samples = max(sc.samples, 1)
        mean_err = self._dist_err[1:, 0] / samples
        rmse = np.sqrt(self._dist_err[1:, 1] / samples)
        sd = np.sqrt(np.maximum(self._dist_err[1:, 1] / samples - mean_err**2, 0.0))
        success = sc.status == "success"
        wp = len(self.waypoints) > 0

        def r4(x: float) -> float:
            return round(float(x), 4)

        return {
            "episode": 0,
            "seed": self.seed,
            "success": success,
            "failure": None if success else sc.status,
            "time_to_goal": None if sc.time_to_goal is None else r4(sc.time_to_goal),
            "min_obstacle_clearance": r4(sc.min_clearance) if self.world.n_obstacles else None,
            "min_robot_separation": r4(sc.min_separation),
            "formation_rmse": r4(math.sqrt(sc.ef_sumsq / samples)),
            "max_formation_error": r4(sc.ef_max),
            "final_formation_error": r4(sc.ef_final),
            "distance_rmse_to_robot0": [r4(x) for x in rmse],
            "distance_sd_to_robot0": [r4(x) for x in sd],
            "path_length": [r4(x) for x in self.path_length],
            "max_path_deviation": r4(math.sqrt(self._wp_sc[S.M_PATH_DEV_SQ])) if wp else None,
            "waypoints_missed": self.waypoints_missed() if wp else None,
            "failure_time": None if success else round(sc.end_time, 3),
            "failure_position": None if success else sc.failure_position,
            "collided_robots": sc.collided_robots,
        }

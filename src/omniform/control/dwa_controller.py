"""``controller.type: dwa`` for the stepped engine: u_i = u_i^f + u_i^dwa (eq. 3.14).

Every robot i, from its own observation only:

1. estimates the formation centroid from its neighbours' relative positions (for a robot it does
   not see, the desired offset p*_j − p*_i stands in): ĉ_i = p_i + (1/N) Σ_j est(p_j − p_i);
2. every ``controller.dwa.period`` builds its local costmap centred on ĉ_i from its sensed obstacle
   points (``control.dwa_costmap``) and runs DWA for the centroid with the formation footprint
   (``control.dwa``), which gives u_i^dwa (held until the next decision);
3. adds its own formation term u_i^f (eq. 3.3, ``control.reactive.formation_term``) every step.

The reference path is the planner's (``planning.enabled``), else the straight line through the
goal points. ``controller.centroid`` applies to the reactive law only; DWA always uses ĉ_i.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from omniform.config import Scenario
from omniform.control import dwa as D  # noqa: N812
from omniform.control import params as P  # noqa: N812
from omniform.control.dwa_costmap import build_observation_fields, costmap_cells
from omniform.control.dwa_path import locate_batch, pad_paths, pad_stops, pass_stops, progress, stop_lengths
from omniform.control.params import waypoint_radius
from omniform.control.reactive.terms import avoidance_input, formation_term, group_scale
from omniform.core.types import ST_UNREACHABLE
from omniform.planning.planner import PlannedPath
from omniform.planning.scenario import (
    footprint_radius,
    goal_points,
    make_planner,
    straight_reference,
    warn_unreachable,
)


def dwa_params(scenario: Scenario, has_path: bool) -> np.ndarray:
    """(N_DWA_PARAMS,) parameter vector of :mod:`omniform.control.dwa` from a scenario."""
    d = scenario.controller.dwa
    a = scenario.actuator
    w = d.weights
    p = np.zeros(D.N_DWA_PARAMS)
    p[D.V_MAX] = float(d.max_speed if d.max_speed is not None else a.max_speed)
    p[D.A_MAX] = float(d.max_accel if d.max_accel is not None else a.max_accel)
    p[D.W_MAX] = d.max_omega
    p[D.ALPHA_MAX] = d.max_alpha
    p[D.PERIOD] = d.period
    p[D.HORIZON] = d.horizon
    p[D.DT] = d.dt
    p[D.FOOTPRINT] = footprint_radius(scenario)
    p[D.CLEAR_MAX] = d.clearance_max
    p[D.DECAY] = d.obstacle_decay
    p[D.FORWARD] = d.forward_point
    p[D.PATH_SCALE] = d.path_scale
    p[D.N_VX], p[D.N_VY], p[D.N_W] = d.samples
    p[D.HAS_PATH] = float(has_path)
    p[D.W_SIGMA] = w.sigma
    p[D.W_HEADING] = w.heading
    p[D.W_CLEARANCE] = w.clearance
    p[D.W_VELOCITY] = w.velocity
    p[D.W_OSCILLATION] = w.oscillation
    p[D.W_OBSTACLE] = w.obstacle
    p[D.W_GOAL_FRONT] = w.goal_front
    p[D.W_ALIGNMENT] = w.alignment
    p[D.W_PATH] = w.path
    p[D.W_GOAL] = w.goal
    p[D.W_AGREEMENT] = w.agreement
    return p


def offset_sums(desired: np.ndarray) -> np.ndarray:
    """(N, 2) Σ_j (p*_j − p*_i) for every robot i, summed over j in order (desired: (N, 2) p*)."""
    d = np.asarray(desired, dtype=np.float64)
    n = d.shape[0]
    out = np.zeros((n, 2))
    for i in range(n):
        sx = 0.0
        sy = 0.0
        for j in range(n):
            sx += float(d[j, 0]) - float(d[i, 0])
            sy += float(d[j, 1]) - float(d[i, 1])
        out[i, 0] = sx
        out[i, 1] = sy
    return out


@njit(cache=True, parallel=True, error_model="numpy")
def centroid_estimates(
    position: np.ndarray,
    rel: np.ndarray,
    rel_valid: np.ndarray,
    nbr_cnt: np.ndarray,
    desired_rel: np.ndarray,
    offsets: np.ndarray,
    n_robots: int,
    out: np.ndarray,
) -> None:
    """ĉ_i = p_i + (1/N) Σ_j est(p_j − p_i): measured for seen neighbours, desired otherwise.

    Each row i uses only its own observation and its own rows of the tables, so a single robot is
    the call with one row (``control.dwa_agent``).

    Args:
        position: (B, R, 2) own odometry; rel (B, R, K, 2), rel_valid (B, R, K): the observation.
        nbr_cnt: (R,) neighbour counts; desired_rel: (R, K, 2) p*_j − p*_i per neighbour slot;
            offsets: (R, 2) Σ_j (p*_j − p*_i) over all N robots (:func:`offset_sums`).
        n_robots: N, the formation's size.
        out: (B, R, 2) centroid estimates.
    """
    b_n, n = position.shape[0], position.shape[1]
    for b in prange(b_n):
        for i in range(n):
            sx = offsets[i, 0]
            sy = offsets[i, 1]
            for k in range(nbr_cnt[i]):
                if rel_valid[b, i, k]:
                    sx += rel[b, i, k, 0] - desired_rel[i, k, 0]
                    sy += rel[b, i, k, 1] - desired_rel[i, k, 1]
            out[b, i, 0] = position[b, i, 0] + sx / n_robots
            out[b, i, 1] = position[b, i, 1] + sy / n_robots


@njit(cache=True, parallel=True, error_model="numpy")
def formation_batch(
    rel: np.ndarray,
    rel_valid: np.ndarray,
    desired_rel: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    c_f: float,
    active: np.ndarray,
    out: np.ndarray,
) -> None:
    """u_i^f (eq. 3.3) for every robot; an unseen neighbour's weight is 0. out: (B, N, 2)."""
    b_n, n, k_n = rel.shape[0], rel.shape[1], rel.shape[2]
    for b in prange(b_n):
        if not active[b]:
            continue
        w = np.zeros(k_n)
        for i in range(n):
            for k in range(nbr_cnt[i]):
                w[k] = nbr_w[i, k] if rel_valid[b, i, k] else 0.0
            out[b, i, 0], out[b, i, 1] = formation_term(rel[b, i], desired_rel[i], w, nbr_cnt[i], c_f)


@njit(cache=True, parallel=True, error_model="numpy")
def neighbour_mean(
    v_nbr: np.ndarray, own: np.ndarray, rel_valid: np.ndarray, nbr_cnt: np.ndarray, out: np.ndarray
) -> None:
    """Mean of the DWA velocities each robot received from its seen graph neighbours (its own when it
    sees none).

    Args:
        v_nbr: (B, R, K, 2) the broadcast DWA velocity of neighbour slot k; own: (B, R, 2) the
            robot's own last DWA velocity; rel_valid: (B, R, K); nbr_cnt: (R,).
        out: (B, R, 2).
    """
    for b in prange(v_nbr.shape[0]):
        for i in range(v_nbr.shape[1]):
            sx = 0.0
            sy = 0.0
            k_n = 0
            for k in range(nbr_cnt[i]):
                if rel_valid[b, i, k]:
                    sx += v_nbr[b, i, k, 0]
                    sy += v_nbr[b, i, k, 1]
                    k_n += 1
            if k_n == 0:
                out[b, i, 0] = own[b, i, 0]
                out[b, i, 1] = own[b, i, 1]
            else:
                out[b, i, 0] = sx / k_n
                out[b, i, 1] = sy / k_n


@njit(cache=True, parallel=True, error_model="numpy")
def robot_push(
    robots: np.ndarray,
    robots_count: np.ndarray,
    radius: float,
    safe: float,
    c_alpha: float,
    active: np.ndarray,
    out: np.ndarray,
) -> None:
    """Robot–robot avoidance from each robot's own view of its teammates (as in the reactive law's
    ``fixes.robot_avoidance``): the continuous eq. 3.7 push off every body closer than ``safe``.

    Args:
        robots: (B, N, R, 2) p_i − p_j of the teammates robot i senses; robots_count: (B, N).
        radius: body radius (m); safe: robot_safe_distance between bodies (m), 0 = off.
        out: (B, N, 2) output.
    """
    for b in prange(robots.shape[0]):
        if not active[b]:
            continue
        away = np.zeros((max(robots.shape[2], 1), 2))
        for i in range(robots.shape[1]):
            out[b, i, 0] = 0.0
            out[b, i, 1] = 0.0
            if safe <= 0.0:
                continue
            m = 0
            for k in range(robots_count[b, i]):
                vx = robots[b, i, k, 0]
                vy = robots[b, i, k, 1]
                nrm = math.sqrt(vx * vx + vy * vy)
                gap = nrm - 2.0 * radius
                if nrm > 1e-12 and gap <= safe:
                    sc = max(gap, 1e-6) / nrm
                    away[m, 0] = vx * sc
                    away[m, 1] = vy * sc
                    m += 1
            out[b, i, 0], out[b, i, 1] = avoidance_input(away, m, safe, c_alpha, True, 0.0, 0.0, 0.0)


@njit(cache=True, parallel=True, error_model="numpy")
def combine(uf: np.ndarray, udwa: np.ndarray, max_speed: float, active: np.ndarray, out: np.ndarray) -> None:
    """u_i = u_i^f + s·u_i^dwa (eq. 3.14) with the largest s in [0, 1] that keeps ‖u_i‖ ≤ max_speed.

    Each robot plans from its own sensing, so the robots' u^dwa differ a little; if the sum were
    clipped by the actuator as a whole, a DWA command at full speed would leave the formation term
    no authority and the shape would shear. Scaling u^dwa first keeps the formation term intact
    (``control.reactive.group_scale``). Shapes: uf, udwa, out (B, N, 2).
    """
    for b in prange(uf.shape[0]):
        if not active[b]:
            continue
        for i in range(uf.shape[1]):
            sc = group_scale(uf[b, i, 0], uf[b, i, 1], udwa[b, i, 0], udwa[b, i, 1], max_speed)
            out[b, i, 0] = uf[b, i, 0] + sc * udwa[b, i, 0]
            out[b, i, 1] = uf[b, i, 1] + sc * udwa[b, i, 1]


def goal_progress(
    ref_path: np.ndarray, ref_cum: np.ndarray, x: float, y: float, s_prev: float, tol: float
) -> float:
    """A robot's new progress along the scenario's goal polyline (``ref_path`` (W, 2), ``ref_cum``
    (W,)) from its centroid estimate (x, y): the nearest point at most 1 m ahead of ``s_prev``, but
    not past a waypoint the estimate has not come within the scorer's waypoint radius of
    (``control.params.waypoint_radius(tol)``, ``dwa_path.pass_stops``: a nearest point on the next
    leg is no proof that the corner was driven); on the last leg and within the goal tolerance
    ``tol`` the polyline counts as done.

    The DWA's own reference passes a waypoint only within ``tol`` (``DWAController.stop_radius``),
    so this progress, which the scorer and the ROS bridge read, is not held back by an estimate
    error of a few centimetres at a corner the centroid did drive."""
    total = float(ref_cum[-1])
    end = ref_path[-1]
    n = len(ref_cum)
    s = progress(ref_path, ref_cum, n, x, y, s_prev, 1.0)
    s, _ = pass_stops(ref_path, ref_cum, n, ref_cum[:-1], n - 1, x, y, s_prev, s, waypoint_radius(tol))
    if s >= total - 2.0 * tol and (x - end[0]) ** 2 + (y - end[1]) ** 2 <= tol * tol:
        s = total
    return float(s)


def initial_reference(
    scenario: Scenario, planner: Any, start: np.ndarray, episode: int | None = None
) -> tuple[np.ndarray, bool]:
    """(P, 2) the first centroid reference from ``start`` (2,) and whether the goal is reachable:
    the planner's path if there is a planner, else the straight lines through the goal points (also
    the stand-in, after the warning, when the planner finds no path)."""
    if planner is None:
        return straight_reference(scenario, start).points, True
    path = planner.plan(start, goal_points(scenario))
    if path is None:
        warn_unreachable(scenario, start, episode)
        return straight_reference(scenario, start).points, False
    return path.points, True


def remaining_goals(scenario: Scenario, ref_cum: np.ndarray, done: float) -> np.ndarray:
    """Goal points not yet passed at progress ``done`` along the scenario's goal polyline (arc
    lengths ``ref_cum``); the last one always."""
    g = goal_points(scenario)
    keep = ref_cum >= done - 1e-9 if len(g) == len(ref_cum) else np.ones(len(g), dtype=bool)
    keep[-1] = True
    return g[keep]


class ObstacleMemory:
    """Each robot's ring of its last ``frames`` decisions' obstacle observations (world points, their
    normals toward the robot, the predicted approach of each), for
    :func:`~omniform.control.dwa_costmap.build_observation_fields`.

    Args:
        rows: R, robots held (B·N in the batch, 1 in ``control.dwa_agent``).
        cfg: ``controller.dwa`` (``obstacle_memory``, ``obstacle_prediction``, ``period``).
        max_speed: cap of a point's predicted approach speed (m/s).

    Attributes:
        q: (R, F, M, 2) points; normal: (R, F, M, 2); shift: (R, F, M) (m); count: (R, F) valid rows.
    """

    def __init__(self, rows: int, cfg: Any, max_speed: float) -> None:
        frames = 1 + int(float(cfg.obstacle_memory) / float(cfg.period) + 1e-9)
        self.q = np.zeros((rows, frames, 1, 2))
        self.normal = np.zeros((rows, frames, 1, 2))
        self.count = np.zeros((rows, frames), dtype=np.int64)
        self.shift = np.zeros((rows, frames, 1))
        self.frame = 0
        self.tau = float(cfg.obstacle_prediction)
        self.period = float(cfg.period)
        self.max_speed = float(max_speed)

    def remember(self, pos: np.ndarray, away: np.ndarray, cnt: np.ndarray, robots: np.ndarray) -> None:
        """Store this decision's observation: world points, their normals (toward the robot) and the
        predicted approach of each point (moving obstacles).

        A point's approach speed is its displacement along its normal since the previous decision
        (matched to the nearest previous point): the closest point of a static convex obstacle only
        slides along the boundary, a moving obstacle's comes toward (or away from) the robot.

        Args:
            pos: (R, 2) own odometry; away: (R, M, 2) p_i − q; cnt: (R,) valid rows of ``away``;
            robots: (R,) bool, which rows to store.
        """
        m = away.shape[1]
        if self.q.shape[2] < m:
            pad = ((0, 0), (0, 0), (0, m - self.q.shape[2]), (0, 0))
            self.q = np.pad(self.q, pad)
            self.normal = np.pad(self.normal, pad)
            self.shift = np.pad(self.shift, pad[:3])
        frames = self.q.shape[1]
        f = self.frame % frames
        prev = (self.frame - 1) % frames
        first = self.frame == 0
        self.frame += 1
        q = pos[:, None, :] - away
        shift = np.zeros(q.shape[:2])
        tau = self.tau
        if tau > 0 and not first:
            qp = self.q[:, prev, :m]
            valid_p = np.arange(m)[None, :] < self.count[:, prev, None]
            d = np.linalg.norm(q[:, :, None, :] - qp[:, None, :, :], axis=-1)
            d = np.where(valid_p[:, None, :], d, np.inf)
            k = d.argmin(axis=2)
            near = np.take_along_axis(d, k[:, :, None], axis=2)[..., 0] < 0.5
            moved = q - np.take_along_axis(qp, k[:, :, None].repeat(2, axis=2), axis=1)
            nrm = np.maximum(np.linalg.norm(away, axis=-1), 1e-12)
            v_n = (moved * away).sum(axis=-1) / nrm / self.period
            # below 0.05 m/s it is sliding along a static boundary or noise
            shift = np.where(near & (v_n > 0.05), np.minimum(v_n, self.max_speed) * tau, 0.0)
        self.q[robots, f, :m] = q[robots]
        self.normal[robots, f, :m] = away[robots]
        self.shift[robots, f, :m] = shift[robots]
        self.count[robots, f] = cnt[robots]


class DWAController:
    """The DWA controller of every robot of every episode (stepper ``Controller`` protocol).

    State per (episode, robot): the virtual heading θ, the last DWA velocity and ω, the progress
    along the reference path, and the robot's progress along the scenario's own goal polyline
    (``ref_s``, which the scorer reads).
    """

    def __init__(self, setup: Any) -> None:
        s: Scenario = setup.scenario
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        self.scenario = s
        self.compiled = c
        d = s.controller.dwa
        self.cfg = d
        self.b, self.n = b, n
        self.zeta = np.zeros((b, n, 2))
        self.ref_s = np.zeros((b, n))
        self.abort = np.zeros(b, dtype=np.int64)
        self.omega = np.zeros((b, n))
        self.u = np.zeros((b, n, 2))
        self.uf = np.zeros((b, n, 2))
        self.theta = np.zeros(b * n)
        self.v_dwa = np.zeros((b * n, 2))
        self.w_dwa = np.zeros(b * n)
        self.ok = np.ones(b * n, dtype=np.bool_)
        self.no_admissible = np.zeros(b, dtype=np.int64)
        self.s_path = np.zeros(b * n)
        self.window = np.zeros((b * n, 3), dtype=np.int64)
        self.targets = np.zeros((b * n, 2))
        self.centroids = np.zeros((b, n, 2))
        self.agree = np.zeros((b, n, 2))
        self.every = max(1, round(float(d.period) / float(c.params[P.DT])))
        self.res = float(d.costmap_resolution)
        m = costmap_cells(float(d.costmap_size), self.res)
        self.fields = np.zeros((b * n, m, m))
        self.origins = np.zeros((b * n, 2))
        self.occ = np.zeros((b * n, m, m), dtype=np.bool_)
        self.sq = np.zeros((b * n, m, m))
        self.lines = d.obstacle_model == "lines"
        self.memory = ObstacleMemory(b * n, d, float(s.actuator.max_speed))
        self.offsets = offset_sums(c.desired)
        self.episode = np.repeat(np.arange(b), n)
        self.reach = float(self.cfg.max_speed or s.actuator.max_speed) * d.horizon * d.dt
        starts = setup.starts.mean(axis=1)
        self.planning = bool(s.planning.enabled)
        self.observed_map = self.planning and s.sensing.mode != "ideal"
        self.planners: list[Any] = []
        self.next_replan = np.zeros(b)
        paths: list[np.ndarray] = []
        self.replans = np.zeros(b, dtype=np.int64)
        if self.planning:
            shared = (
                None if self.observed_map else make_planner(s, c.world, setup.starts.reshape(-1, 2), False)
            )
            for e in range(b):
                pl = (
                    make_planner(s, c.world, setup.starts.reshape(-1, 2), True)
                    if self.observed_map
                    else shared
                )
                self.planners.append(pl)
                points, reachable = initial_reference(s, pl, starts[e], e)
                if not reachable:
                    self.abort[e] = ST_UNREACHABLE
                self.replans[e] = 1
                paths.append(points)
        else:
            paths = [initial_reference(s, None, starts[e])[0] for e in range(b)]
        self.paths, self.cums, self.counts = pad_paths(paths)
        # the goal's intermediate waypoints along each path, which the centroid must reach in turn
        self.stop_radius = float(s.goal.tolerance)
        self.stops, self.n_stops = pad_stops([stop_lengths(p, goal_points(s)) for p in paths])
        self.prm = dwa_params(s, self.planning)
        self.max_speed = float(s.actuator.max_speed)
        self.ur = np.zeros((b, n, 2))
        self.radius = float(c.params[P.RADIUS])
        self.robot_safe = float(c.params[P.ROBOT_SAFE])

    # -- planning in lidar mode: the map grows from what the robots sense
    def _replan(self, step: int, odom: Any, obs: Any, active: np.ndarray) -> None:
        t = step * float(self.compiled.params[P.DT])
        changed = False
        for e in np.nonzero(active)[0]:
            pl = self.planners[e]
            cnt = obs.away_count[e]
            pts = [odom.position[e, i] - obs.away[e, i, : cnt[i]] for i in range(self.n)]
            pl.observe(np.concatenate(pts))
            if t < self.next_replan[e]:
                continue
            self.next_replan[e] = t + float(self.scenario.planning.replan_period)
            if not pl.needs_replan():
                continue
            start = self.centroids[e].mean(axis=0)
            goals = self._remaining_goals(int(e))
            path: PlannedPath | None = pl.plan(start, goals)
            self.replans[e] += 1
            if path is None:
                warn_unreachable(self.scenario, start, int(e))
                self.abort[e] = ST_UNREACHABLE
                continue
            self._set_path(int(e), path.points, goals)
            changed = True
        if changed:
            self.s_path[:] = np.where(np.isin(self.episode, np.nonzero(active)[0]), 0.0, self.s_path)

    def _remaining_goals(self, e: int) -> np.ndarray:
        """Goal points not yet passed by episode e's slowest robot (along the scenario's polyline)."""
        return remaining_goals(self.scenario, self.compiled.ref_cum, float(self.ref_s[e].min()))

    def _set_path(self, e: int, points: np.ndarray, goals: np.ndarray) -> None:
        """Episode e's new reference ``points`` (P, 2), planned through ``goals`` (W, 2)."""
        p = np.asarray(points, dtype=np.float64)
        width = self.paths.shape[1]
        if len(p) > width:
            grow = len(p) - width
            self.paths = np.concatenate([self.paths, np.repeat(self.paths[:, -1:], grow, axis=1)], axis=1)
            self.cums = np.concatenate([self.cums, np.repeat(self.cums[:, -1:], grow, axis=1)], axis=1)
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        self.paths[e, : len(p)] = p
        self.paths[e, len(p) :] = p[-1]
        self.cums[e, : len(p)] = cum
        self.cums[e, len(p) :] = cum[-1]
        self.counts[e] = len(p)
        st = stop_lengths(p, goals)
        if len(st) > self.stops.shape[1]:
            grow = len(st) - self.stops.shape[1]
            self.stops = np.concatenate([self.stops, np.full((self.b, grow), np.inf)], axis=1)
        self.stops[e] = np.inf
        self.stops[e, : len(st)] = st
        self.n_stops[e] = len(st)
        self.s_path[self.episode == e] = 0.0

    def command(
        self, step: int, odom: Any, obs: Any, centroid: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        c = self.compiled
        centroid_estimates(
            odom.position,
            obs.rel,
            obs.rel_valid,
            c.nbr_cnt,
            c.desired_rel,
            self.offsets,
            self.n,
            self.centroids,
        )
        formation_batch(
            obs.rel, obs.rel_valid, c.desired_rel, c.nbr_w, c.nbr_cnt, float(c.params[P.C_F]), active, self.uf
        )
        if self.observed_map:
            self._replan(step, odom, obs, active)
        if step % self.every == 0:
            self._advance_goal_progress(active)
            robots = np.repeat(active, self.n)
            cen = self.centroids.reshape(-1, 2)
            pos = odom.position.reshape(-1, 2)
            m = obs.away.shape[2]
            self.memory.remember(pos, obs.away.reshape(-1, m, 2), obs.away_count.reshape(-1), robots)
            mem = self.memory
            build_observation_fields(
                mem.q,
                mem.normal,
                mem.shift,
                mem.count,
                cen,
                self.lines,
                self.res,
                robots,
                self.origins,
                self.fields,
                self.occ,
                self.sq,
            )
            locate_batch(
                self.paths,
                self.cums,
                self.counts,
                self.episode,
                cen,
                robots,
                2.0,
                float(self.cfg.lookahead),
                self.reach,
                self.stops,
                self.n_stops,
                self.stop_radius,
                self.s_path,
                self.window,
                self.targets,
            )
            # what each robot received: its graph neighbours' last broadcast DWA velocities
            v = self.v_dwa.reshape(self.b, self.n, 2)
            neighbour_mean(v[:, c.nbr], v, obs.rel_valid, c.nbr_cnt, self.agree)
            D.choose_batch(
                self.fields,
                self.origins,
                self.res,
                cen,
                self.theta,
                self.v_dwa.copy(),
                self.w_dwa.copy(),
                self.agree.reshape(-1, 2),
                self.paths,
                self.cums,
                self.episode,
                self.window,
                self.targets,
                robots,
                self.prm,
                self.v_dwa,
                self.w_dwa,
                self.ok,
            )
            self.theta[robots] += self.w_dwa[robots] * float(self.cfg.period)
            bad = (~self.ok).reshape(self.b, self.n).any(axis=1) & active
            self.no_admissible[bad] += 1
        robot_push(
            obs.robots,
            obs.robots_count,
            self.radius,
            self.robot_safe,
            float(c.params[P.C_ALPHA]),
            active,
            self.ur,
        )
        self.uf[active] += self.ur[active]
        combine(self.uf, self.v_dwa.reshape(self.b, self.n, 2), self.max_speed, active, self.u)
        return self.u, self.omega

    def _advance_goal_progress(self, active: np.ndarray) -> None:
        """Each robot's progress along the scenario's goal polyline, from its own centroid estimate."""
        c = self.compiled
        if len(c.ref_cum) < 2:
            return
        tol = float(self.scenario.goal.tolerance)
        for e in np.nonzero(active)[0]:
            for i in range(self.n):
                x, y = self.centroids[e, i]
                self.ref_s[e, i] = goal_progress(c.ref_path, c.ref_cum, x, y, self.ref_s[e, i], tol)

    def planned_path(self, b: int) -> np.ndarray:
        """(P, 2) episode b's current reference path for the centroid (the last plan) in m."""
        return self.paths[b, : self.counts[b]].copy()

    def episode_extras(self, b: int) -> dict[str, Any]:
        out: dict[str, Any] = {"dwa_decisions_without_admissible_sample": int(self.no_admissible[b])}
        if self.planning:
            out["planned_path_length"] = float(self.cums[b, self.counts[b] - 1])
            out["replans"] = int(self.replans[b])
        return out

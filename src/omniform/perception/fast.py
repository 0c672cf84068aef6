"""Batched perception in compiled code: what the controllers need from every robot's scan.

:class:`FastPerception` is the drop-in, compiled counterpart of
:class:`omniform.perception.pipeline.BatchPerception`: one numba kernel, parallel (``prange``)
over episodes × robots, runs per scan the same steps as :func:`~omniform.perception.pipeline.perceive`
with a :class:`~omniform.perception.neighbours.NeighbourTracker`:

1. validation (NaN, negative, 0 and out-of-range readings → no return);
2. clustering (range-jump and gap rules, merge across ±180°; ``clustering.cluster_scan``);
3. neighbour tracking (robot candidates by extent, known-radius centre fit — the shroud-radius
   correction —, gated minimum-cost association to the predictions, TRACKED / COASTING / LOST /
   RECOVERED states, own-motion compensation; ``neighbours.NeighbourTracker.update``);
4. per non-robot cluster the closest point of its fitted outline (``obstacles.fit_obstacle``),
   nearest first.

It skips what the controllers do not use (fitted shapes, per-scan statistics). The Python library
stays the reference (the ROS 2 node calls it on real scans); ``tests/perception/test_fast.py``
checks that both give the same neighbours and closest points on the same scans.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit, prange

from omniform.perception._cache import invalidate_stale_perception_cache
from omniform.perception.clustering import ClusterParams
from omniform.perception.fast_fit import N_OP, assign, known_circle, obstacle_closest
from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.perception.neighbours import NeighbourState, TrackerParams
from omniform.perception.obstacles import ObstacleParams

__all__ = ["FastPerception"]

invalidate_stale_perception_cache()

LOST = int(NeighbourState.LOST)
TRACKED = int(NeighbourState.TRACKED)
COASTING = int(NeighbourState.COASTING)
RECOVERED = int(NeighbourState.RECOVERED)
_INFEASIBLE = 1e9

# parameter vector positions
(CP_JUMP_MIN, CP_JUMP_FACTOR, CP_NOISE_REL, CP_MAX_GAP, CP_MIN_POINTS, CP_FULL, CP_INC, CP_MIN_R, CP_MAX_R,
 N_CP) = range(10)
(TP_SHROUD, TP_MARGIN, TP_GATE, TP_RECOVER, TP_ACQUIRE, TP_LOST_AFTER, TP_VGAIN, TP_MAX_STEP, TP_ODO_GAIN,
 N_TP) = range(10)


def cluster_param_vector(cfg: LidarConfig, p: ClusterParams) -> np.ndarray:
    v = np.zeros(N_CP)
    v[CP_JUMP_MIN], v[CP_JUMP_FACTOR], v[CP_NOISE_REL] = p.jump_min, p.jump_factor, p.noise_rel
    v[CP_MAX_GAP], v[CP_MIN_POINTS] = p.max_gap, p.min_points
    v[CP_FULL], v[CP_INC] = float(cfg.full_circle), cfg.angle_increment
    v[CP_MIN_R], v[CP_MAX_R] = cfg.min_range, cfg.max_range
    return v


def tracker_param_vector(p: TrackerParams) -> np.ndarray:
    v = np.zeros(N_TP)
    v[TP_SHROUD], v[TP_MARGIN], v[TP_GATE], v[TP_RECOVER] = p.shroud_radius, p.margin, p.gate, p.recover_gate
    v[TP_ACQUIRE] = p.recover_gate if p.acquire_gate is None else p.acquire_gate
    v[TP_LOST_AFTER], v[TP_VGAIN], v[TP_MAX_STEP] = p.lost_after, p.velocity_gain, p.max_step
    v[TP_ODO_GAIN] = p.odometry_gain
    return v


def obstacle_param_vector(p: ObstacleParams) -> np.ndarray:
    return np.array([p.circle_ratio, p.max_circle_radius, p.split_tol_min, p.split_tol_rel,
                     p.min_circle_points, p.fit_range], dtype=np.float64)[:N_OP]


@njit(cache=True, inline="always", error_model="numpy")
def _joins(r: np.ndarray, px: np.ndarray, py: np.ndarray, a: int, b: int, steps: int, cp: np.ndarray) -> bool:
    """Whether returns a and b (``steps`` beams apart) belong to one cluster (``cluster_scan``)."""
    if steps - 1 > cp[CP_MAX_GAP]:
        return False
    far = max(r[a], r[b])
    thr = max(cp[CP_JUMP_MIN], cp[CP_JUMP_FACTOR] * steps * cp[CP_INC] * far) + cp[CP_NOISE_REL] * far
    dx = px[a] - px[b]
    dy = py[a] - py[b]
    return dx * dx + dy * dy <= thr * thr


@njit(cache=True, error_model="numpy")
def _clusters(
    r: np.ndarray, px: np.ndarray, py: np.ndarray, cp: np.ndarray, order: np.ndarray, start: np.ndarray
) -> int:
    """Cluster a validated scan; cluster k's beams are order[start[k]:start[k+1]]. Returns the count."""
    beams = r.shape[0]
    f = 0
    for j in range(beams):
        if math.isfinite(r[j]):
            order[f] = j
            f += 1
    if f == 0:
        return 0
    # groups of consecutive returns: gstart[g] .. gstart[g+1] in the finite list
    gstart = np.empty(f + 1, dtype=np.int64)
    g = 0
    gstart[0] = 0
    for k in range(1, f):
        if not _joins(r, px, py, order[k - 1], order[k], order[k] - order[k - 1], cp):
            g += 1
            gstart[g] = k
    g += 1
    gstart[g] = f
    full = cp[CP_FULL] > 0.5
    fin = order[:f].copy()
    sizes = np.empty(g, dtype=np.int64)
    if full and g > 1 and _joins(r, px, py, fin[f - 1], fin[0], fin[0] + beams - fin[f - 1], cp):
        # the last group continues into the first across the seam: it becomes cluster 0
        s_last = gstart[g - 1]
        order[: f - s_last] = fin[s_last:]
        order[f - s_last : f] = fin[:s_last]
        sizes[0] = (f - s_last) + gstart[1]
        for k in range(1, g - 1):
            sizes[k] = gstart[k + 1] - gstart[k]
        g -= 1
    else:
        for k in range(g):
            sizes[k] = gstart[k + 1] - gstart[k]
        if full and g == 1 and f > 1:
            # one cluster all around: start it after its largest internal gap
            best = -1
            cut = 0
            for k in range(f):
                nxt = fin[k + 1] if k + 1 < f else fin[0] + beams
                if nxt - fin[k] > best:
                    best = nxt - fin[k]
                    cut = k + 1
            order[: f - cut] = fin[cut:]
            order[f - cut : f] = fin[:cut]
    # drop clusters below min_points, compacting the order list
    kept = 0
    src = 0
    dst = 0
    start[0] = 0
    for k in range(g):
        n = sizes[k]
        if n >= cp[CP_MIN_POINTS]:
            for q in range(n):
                order[dst + q] = order[src + q]
            dst += n
            kept += 1
            start[kept] = dst
        src += n
    return kept


@njit(cache=True, error_model="numpy")
def _small(pts: np.ndarray, limit: float) -> bool:
    """Whether no two points are farther apart than ``limit`` (cluster extent ≤ limit)."""
    n = pts.shape[0]
    lim2 = limit * limit
    for a in range(n):
        for b in range(a + 1, n):
            dx = pts[a, 0] - pts[b, 0]
            dy = pts[a, 1] - pts[b, 1]
            if dx * dx + dy * dy > lim2:
                return False
    return True


@njit(cache=True, error_model="numpy")
def _match(
    rows: np.ndarray, refs: np.ndarray, n_refs: int, gates: np.ndarray, centres: np.ndarray,
    taken: np.ndarray, matched: np.ndarray,
) -> None:
    """Gated minimum-cost association of track rows to the free candidate centres (in place).

    refs: (n_refs, T, 2) reference positions per track; the cost is the smallest distance to any.
    """
    nr = rows.shape[0]
    nc = centres.shape[0]
    free = np.empty(nc, dtype=np.int64)
    nf = 0
    for c in range(nc):
        if not taken[c]:
            free[nf] = c
            nf += 1
    if nr == 0 or nf == 0:
        return
    cost = np.empty((nr, nf))
    any_ok = False
    for a in range(nr):
        t = rows[a]
        for b in range(nf):
            best = np.inf
            for q in range(n_refs):
                best = min(best, math.hypot(refs[q, t, 0] - centres[free[b], 0],
                                            refs[q, t, 1] - centres[free[b], 1]))
            if best <= gates[a]:
                cost[a, b] = best
                any_ok = True
            else:
                cost[a, b] = _INFEASIBLE
    if not any_ok:
        return
    col = assign(cost)
    for a in range(nr):
        b = col[a]
        if b >= 0 and cost[a, b] < _INFEASIBLE:
            matched[rows[a]] = free[b]
            taken[free[b]] = True



@njit(cache=True, error_model="numpy")
def scan_clusters(
    raw: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray, mount_x: float, mount_y: float, cp: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Validated ranges (beams,), robot-frame points px, py (beams,) and the clusters (``order``,
    ``start``, count ``nc``, see :func:`_clusters`) of one raw scan."""
    beams = raw.shape[0]
    r = np.empty(beams)
    px = np.empty(beams)
    py = np.empty(beams)
    for j in range(beams):
        x = raw[j]
        # NaN, negative, zero and out-of-range readings are no return (validate_scan_stats)
        if math.isnan(x) or x <= 0.0 or x < cp[CP_MIN_R] or (x > cp[CP_MAX_R] and math.isfinite(x)):
            x = np.inf
        r[j] = x
        if x < np.inf:
            px[j] = x * cos_b[j] + mount_x
            py[j] = x * sin_b[j] + mount_y
    order = np.empty(beams, dtype=np.int64)
    start = np.empty(beams + 1, dtype=np.int64)
    nc = _clusters(r, px, py, cp, order, start)
    return r, px, py, order, start, nc

@njit(cache=True, error_model="numpy")
def _perceive_one(
    raw: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray, mount_x: float, mount_y: float,
    cp: np.ndarray, tp: np.ndarray, op: np.ndarray, n_tracks: int,
    prior: np.ndarray, est: np.ndarray, vel: np.ndarray, states: np.ndarray, misses: np.ndarray,
    seen: np.ndarray, yaw: np.ndarray, motion: np.ndarray, has_motion: bool,
    nbr_motion: np.ndarray, has_nbr_motion: bool, cluster_of: np.ndarray, closest: np.ndarray,
) -> int:
    """One robot's scan: updates its track arrays in place, writes obstacle closest points
    (nearest first, at most closest.shape[0]) and returns the number of obstacle clusters."""
    r, px, py, order, start, nc = scan_clusters(raw, cos_b, sin_b, mount_x, mount_y, cp)
    f = start[nc] if nc > 0 else 0
    pts = np.empty((f, 2))
    rr = np.empty(f)
    for q in range(f):
        pts[q, 0] = px[order[q]]
        pts[q, 1] = py[order[q]]
        rr[q] = r[order[q]]

    # --- neighbours (NeighbourTracker.update)
    T = n_tracks
    moved = np.empty((T, 2))
    c = 1.0
    s = 0.0
    if has_motion:
        c = math.cos(motion[2])
        s = math.sin(motion[2])
        yaw[0] += motion[2]
    # told[t]: track t's robot broadcast its displacement (a NaN row: it told nothing, e.g. it is
    # no graph neighbour)
    told = np.zeros(T, dtype=np.bool_)
    for t in range(T):
        told[t] = has_nbr_motion and not (math.isnan(nbr_motion[t, 0]) or math.isnan(nbr_motion[t, 1]))
    for t in range(T):
        vx = vel[t, 0]
        vy = vel[t, 1]
        vel[t, 0] = vx * c + vy * s
        vel[t, 1] = -vx * s + vy * c
        ex = est[t, 0] - (motion[0] if has_motion else 0.0)
        ey = est[t, 1] - (motion[1] if has_motion else 0.0)
        if told[t]:  # the neighbour's broadcast odometry (NeighbourTracker._move)
            ex += nbr_motion[t, 0]
            ey += nbr_motion[t, 1]
        moved[t, 0] = ex * c + ey * s
        moved[t, 1] = -ex * s + ey * c
    refs = np.empty((2, T, 2))  # [pred] for active tracks, [moved, prior_now] for lost ones
    cy_ = math.cos(yaw[0])
    sy_ = math.sin(yaw[0])
    for t in range(T):
        sx = vel[t, 0]
        sy = vel[t, 1]
        nrm = math.hypot(sx, sy)
        if nrm > tp[TP_MAX_STEP]:
            sx *= tp[TP_MAX_STEP] / nrm
            sy *= tp[TP_MAX_STEP] / nrm
        refs[0, t, 0] = moved[t, 0] + sx
        refs[0, t, 1] = moved[t, 1] + sy
    pred = refs[0].copy()
    limit = 2.0 * tp[TP_SHROUD] + tp[TP_MARGIN]
    cand = np.empty(nc, dtype=np.int64)
    n_cand = 0
    for k in range(nc):
        if _small(pts[start[k] : start[k + 1]], limit):
            cand[n_cand] = k
            n_cand += 1
    centres = np.empty((n_cand, 2))
    for q in range(n_cand):
        k = cand[q]
        centres[q, 0], centres[q, 1] = known_circle(pts[start[k] : start[k + 1]], tp[TP_SHROUD], 10)
    matched = -np.ones(T, dtype=np.int64)
    taken = np.zeros(n_cand, dtype=np.bool_)
    n_act = 0
    for t in range(T):
        if states[t] != LOST:
            n_act += 1
    act = np.empty(n_act, dtype=np.int64)
    lost = np.empty(T - n_act, dtype=np.int64)
    gate_act = np.full(n_act, tp[TP_GATE])
    gate_lost = np.empty(T - n_act)
    a = 0
    b = 0
    for t in range(T):
        if states[t] != LOST:
            act[a] = t
            a += 1
        else:
            lost[b] = t
            gate_lost[b] = tp[TP_RECOVER] if seen[t] else tp[TP_ACQUIRE]
            b += 1
    _match(act, refs, 1, gate_act, centres, taken, matched)
    for t in range(T):
        refs[0, t, 0] = moved[t, 0]
        refs[0, t, 1] = moved[t, 1]
        if told[t] and seen[t]:  # dead-reckoned stale estimate only (NeighbourTracker.update)
            refs[1, t, 0] = moved[t, 0]
            refs[1, t, 1] = moved[t, 1]
        else:
            refs[1, t, 0] = prior[t, 0] * cy_ + prior[t, 1] * sy_
            refs[1, t, 1] = -prior[t, 0] * sy_ + prior[t, 1] * cy_
    _match(lost, refs, 2, gate_lost, centres, taken, matched)
    g = tp[TP_VGAIN]
    is_robot = np.zeros(nc, dtype=np.bool_)
    for t in range(T):
        cluster_of[t] = -1
        if matched[t] >= 0:
            mx = centres[matched[t], 0]
            my = centres[matched[t], 1]
            if states[t] != LOST:
                vel[t, 0] = (1.0 - g) * vel[t, 0] + g * (mx - moved[t, 0])
                vel[t, 1] = (1.0 - g) * vel[t, 1] + g * (my - moved[t, 1])
            else:
                vel[t, 0] = 0.0
                vel[t, 1] = 0.0
            if told[t] and states[t] != LOST:  # blend with the dead-reckoned estimate
                est[t, 0] = moved[t, 0] + tp[TP_ODO_GAIN] * (mx - moved[t, 0])
                est[t, 1] = moved[t, 1] + tp[TP_ODO_GAIN] * (my - moved[t, 1])
            else:
                est[t, 0] = mx
                est[t, 1] = my
            states[t] = RECOVERED if (states[t] == LOST and seen[t]) else TRACKED
            misses[t] = 0
            seen[t] = True
            cluster_of[t] = cand[matched[t]]
            is_robot[cand[matched[t]]] = True
        else:
            misses[t] += 1
            if misses[t] >= tp[TP_LOST_AFTER]:
                states[t] = LOST
                est[t, 0] = moved[t, 0]
                est[t, 1] = moved[t, 1]
                vel[t, 0] = 0.0
                vel[t, 1] = 0.0
            else:
                states[t] = COASTING
                est[t, 0] = pred[t, 0]
                est[t, 1] = pred[t, 1]
                vel[t, 0] *= 0.5
                vel[t, 1] *= 0.5

    # --- obstacles: every other cluster, closest point of its outline, nearest first (stable)
    m_max = closest.shape[0]
    qx = np.empty(nc)
    qy = np.empty(nc)
    qd = np.empty(nc)
    n_obs = 0
    for k in range(nc):
        if is_robot[k]:
            continue
        x, y = obstacle_closest(pts[start[k] : start[k + 1]], rr[start[k] : start[k + 1]], op)
        d = math.hypot(x, y)
        pos = n_obs
        while pos > 0 and qd[pos - 1] > d:  # insertion sort keeps ties in cluster order
            qx[pos] = qx[pos - 1]
            qy[pos] = qy[pos - 1]
            qd[pos] = qd[pos - 1]
            pos -= 1
        qx[pos] = x
        qy[pos] = y
        qd[pos] = d
        n_obs += 1
    for m in range(min(m_max, n_obs)):
        closest[m, 0] = qx[m]
        closest[m, 1] = qy[m]
    return n_obs


@njit(cache=True, parallel=True, error_model="numpy")
def perceive_batch(
    ranges: np.ndarray, cos_b: np.ndarray, sin_b: np.ndarray, mount_x: float, mount_y: float,
    cp: np.ndarray, tp: np.ndarray, op: np.ndarray, n_tracks: np.ndarray,
    prior: np.ndarray, est: np.ndarray, vel: np.ndarray, states: np.ndarray, misses: np.ndarray,
    seen: np.ndarray, yaw: np.ndarray, motion: np.ndarray, has_motion: bool,
    nbr_motion: np.ndarray, has_nbr_motion: bool, active: np.ndarray,
    cluster_of: np.ndarray, closest: np.ndarray, n_obstacles: np.ndarray,
) -> None:
    """Every active episode's robots, in parallel over episodes × robots.

    Shapes: ranges (B, N, beams); n_tracks (N,); prior/est/vel (B, N, T, 2); states/misses/seen/
    cluster_of (B, N, T); yaw (B, N, 1); motion (B, N, 3); nbr_motion (B, N, T, 2) (the tracked
    robots' broadcast displacements, previous robot frame); active (B,); closest (B, N, M, 2);
    n_obstacles (B, N) (all obstacle clusters, of which the first min(M, ·) are in ``closest``).
    """
    B = ranges.shape[0]
    N = ranges.shape[1]
    for q in prange(B * N):
        b = q // N
        i = q % N
        if not active[b]:
            continue
        T = n_tracks[i]
        n_obstacles[b, i] = _perceive_one(
            ranges[b, i], cos_b, sin_b, mount_x, mount_y, cp, tp, op, T,
            prior[b, i, :T], est[b, i, :T], vel[b, i, :T], states[b, i, :T], misses[b, i, :T],
            seen[b, i, :T], yaw[b, i], motion[b, i], has_motion, nbr_motion[b, i, :T], has_nbr_motion,
            cluster_of[b, i, :T], closest[b, i],
        )


class FastPerception:
    """Compiled :class:`~omniform.perception.pipeline.BatchPerception`: same constructor, same outputs.

    Args:
        episodes: B.
        neighbours: per robot the robot indices it tracks (row k of the outputs = k-th entry).
        desired: (N, 2) desired formation positions (world frame): the re-acquisition reference.
        cfg: the lidar.
        headings: (B, N) initial yaw in rad; zero when omitted.
        max_obstacles: M, obstacle rows kept per robot (nearest first).
        tracker_params, cluster_params, obstacle_params: as for ``perceive``.
        start: (N, 2) or (B, N, 2) expected start positions (world frame), the start prediction;
            default ``desired``.
    """

    def __init__(
        self,
        episodes: int,
        neighbours: Sequence[Sequence[int]],
        desired: np.ndarray,
        cfg: LidarConfig,
        headings: np.ndarray | None = None,
        max_obstacles: int = 16,
        tracker_params: TrackerParams | None = None,
        cluster_params: ClusterParams | None = None,
        obstacle_params: ObstacleParams | None = None,
        start: np.ndarray | None = None,
    ):
        B = int(episodes)
        N = len(neighbours)
        self.cfg = cfg
        self.episodes = B
        self.n_robots = N
        self.max_neighbours = max((len(n) for n in neighbours), default=0)
        self.max_obstacles = int(max_obstacles)
        T = max(self.max_neighbours, 1)
        tpar = TrackerParams(shroud_radius=cfg.shroud_radius) if tracker_params is None else tracker_params
        self.tracker_params = tpar
        self._cp = cluster_param_vector(cfg, ClusterParams() if cluster_params is None else cluster_params)
        self._tp = tracker_param_vector(tpar)
        self._op = obstacle_param_vector(ObstacleParams() if obstacle_params is None else obstacle_params)
        ang = beam_angles(cfg, body_frame=True)
        self._cos = np.cos(ang)
        self._sin = np.sin(ang)
        self.ids = -np.ones((N, T), dtype=np.int64)
        self.n_tracks = np.zeros(N, dtype=np.int64)
        for i, nb in enumerate(neighbours):
            self.ids[i, : len(nb)] = list(nb)
            self.n_tracks[i] = len(nb)
        hd = np.zeros((B, N)) if headings is None else np.broadcast_to(np.asarray(headings, float), (B, N))
        d = np.asarray(desired, dtype=np.float64)
        s0 = d if start is None else np.asarray(start, dtype=np.float64)
        s0 = np.broadcast_to(s0, (B, N, 2))
        self.prior = np.zeros((B, N, T, 2))
        self.start_rel = np.zeros((B, N, T, 2))
        c, s = np.cos(hd), np.sin(hd)
        for i, nb in enumerate(neighbours):
            k = len(nb)
            if k == 0:
                continue
            w = d[list(nb)] - d[i]  # (k, 2) world frame → robot frame: R(−heading)
            self.prior[:, i, :k, 0] = w[None, :, 0] * c[:, i, None] + w[None, :, 1] * s[:, i, None]
            self.prior[:, i, :k, 1] = -w[None, :, 0] * s[:, i, None] + w[None, :, 1] * c[:, i, None]
            ws = s0[:, list(nb)] - s0[:, i : i + 1]  # (B, k, 2)
            self.start_rel[:, i, :k, 0] = ws[..., 0] * c[:, i, None] + ws[..., 1] * s[:, i, None]
            self.start_rel[:, i, :k, 1] = -ws[..., 0] * s[:, i, None] + ws[..., 1] * c[:, i, None]
        self.reset()

    def reset(self) -> None:
        """Every track back to the start: LOST (not yet seen) at its start prediction."""
        B, N, T = self.prior.shape[:3]
        self.est = self.start_rel.copy()
        self.vel = np.zeros((B, N, T, 2))
        self.states = np.full((B, N, T), LOST, dtype=np.int64)
        self.misses = np.full((B, N, T), int(self.tracker_params.lost_after), dtype=np.int64)
        self.seen = np.zeros((B, N, T), dtype=np.bool_)
        self.yaw = np.zeros((B, N, 1))
        self.cluster = -np.ones((B, N, T), dtype=np.int64)
        self.closest = np.zeros((B, N, self.max_obstacles, 2))
        self.n_obstacles = np.zeros((B, N), dtype=np.int64)

    def update(
        self, ranges: np.ndarray, own_motion: np.ndarray | None = None, active: np.ndarray | None = None,
        neighbour_motion: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Perceive every robot's scan (robot frame), as ``BatchPerception.update``.

        Args:
            ranges: (B, N, beams) scans.
            own_motion: optional (B, N, 3) dx, dy, dyaw since the previous scan (previous robot frame).
            active: optional (B,) bool; episodes marked False are left untouched (finished ones).
            neighbour_motion: optional (B, N, K, 2) the tracked robots' own displacements since the
                previous scan (their broadcast odometry), in each robot's previous frame; a NaN row
                means that robot told nothing (as if ``neighbour_motion`` were None for it).

        Returns:
            ``rel`` (B, N, K, 2), ``valid`` (B, N, K) bool, ``away`` (B, N, M, 2) = −closest point,
            ``count`` (B, N) valid obstacle rows. Track states are in ``self.states``, matched
            clusters in ``self.cluster``.
        """
        B, N = self.episodes, self.n_robots
        r = np.ascontiguousarray(ranges, dtype=np.float64)
        if r.ndim != 3 or r.shape[:2] != (B, N) or r.shape[2] != self.cfg.beams:
            raise ValueError(f"ranges must be ({B}, {N}, {self.cfg.beams}), got {r.shape}")
        has_motion = own_motion is not None
        motion = (np.ascontiguousarray(own_motion, dtype=np.float64) if has_motion
                  else np.zeros((B, N, 3)))
        if motion.shape != (B, N, 3):
            raise ValueError(f"own_motion must be ({B}, {N}, 3), got {motion.shape}")
        act = np.ones(B, dtype=np.bool_) if active is None else np.ascontiguousarray(active, dtype=np.bool_)
        T = self.prior.shape[2]
        has_nm = neighbour_motion is not None
        nm = np.zeros((B, N, T, 2))
        if neighbour_motion is not None:
            given = np.asarray(neighbour_motion, dtype=np.float64)
            K0 = self.max_neighbours
            if given.shape != (B, N, K0, 2):
                raise ValueError(f"neighbour_motion must be ({B}, {N}, {K0}, 2), got {given.shape}")
            nm[:, :, :K0] = given
        mx, my = (float(v) for v in self.cfg.mount_offset)
        perceive_batch(
            r, self._cos, self._sin, mx, my, self._cp, self._tp, self._op, self.n_tracks,
            self.prior, self.est, self.vel, self.states, self.misses, self.seen, self.yaw, motion,
            has_motion, nm, has_nm, act, self.cluster, self.closest, self.n_obstacles,
        )
        K = self.max_neighbours
        count = np.minimum(self.n_obstacles, self.max_obstacles)
        rows = np.arange(self.max_obstacles)[None, None, :] < count[..., None]
        away = np.where(rows[..., None], -self.closest, 0.0)
        slot = np.arange(K)[None, :] < self.n_tracks[:, None]  # (N, K)
        valid = (self.states[..., :K] != LOST) & slot[None]
        rel = np.where(slot[None, ..., None], self.est[:, :, :K], 0.0)
        return rel, valid, away, count

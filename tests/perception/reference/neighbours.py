"""Reference neighbour detection and tracking from one robot's scan clusters (numpy; the readable
counterpart of :mod:`omniform.perception.tracking`), in the robot's own frame.

A neighbour is seen as an arc of its lidar shroud (a cylinder of known radius). Per scan:

1. *Candidates*: clusters that fit a small circle (extent ≤ 2·shroud radius + margin).
2. *Centre*: least-squares fit of a circle with the known radius to the cluster's points,
   started from the mean point pushed outward along its bearing by the radius (the returns lie
   on the near side of the shroud).
3. *Association*: every tracked neighbour has a prediction (last estimate plus its smoothed
   per-scan displacement, moved by the robot's own motion when given); candidates are assigned
   to predictions by minimum total distance (Hungarian, ``scipy.optimize.linear_sum_assignment``)
   inside a gate. Lost neighbours are re-acquired afterwards from the remaining candidates, near
   their stale estimate or their formation prior, inside a wider gate (``recover_gate``; a
   neighbour never seen yet uses ``acquire_gate``, around its start prediction).
4. *State*: a neighbour unmatched for fewer than ``lost_after`` scans is COASTING (its prediction
   is reported, still valid), then LOST (its last estimate is kept as a stale value, not valid),
   and RECOVERED on the scan it is matched again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from tests.perception.reference.clustering import Cluster
from tests.perception.reference.identity import empty_table, identify, verify

from omniform.perception.params import NeighbourState, TrackerParams

__all__ = [
    "NeighbourEstimate",
    "NeighbourTracker",
    "fit_known_circle",
    "robot_candidates",
]

_INFEASIBLE = 1e9


@dataclass(frozen=True)
class NeighbourEstimate:
    """Output of :meth:`NeighbourTracker.update`, one row per tracked neighbour.

    Attributes:
        ids: (K,) robot indices of the neighbours, in the order given to the tracker.
        rel: (K, 2) estimated p_j − p_i in the robot frame in m (stale for LOST rows).
        valid: (K,) bool, whether ``rel`` is current (TRACKED, RECOVERED or COASTING).
        states: (K,) :class:`NeighbourState` values.
        cluster: (K,) index of the matched cluster in this scan's cluster list, −1 if none.
        misses: (K,) consecutive unmatched scans.
    """

    ids: np.ndarray
    rel: np.ndarray
    valid: np.ndarray
    states: np.ndarray
    cluster: np.ndarray
    misses: np.ndarray


def fit_known_circle(points: np.ndarray, radius: float, iterations: int = 10) -> np.ndarray:
    """Centre (2,) of the circle of the given radius that best fits ``points`` (robot frame).

    Gauss–Newton on the residuals ‖p_k − c‖ − radius, started from the mean point pushed outward
    (away from the sensor at the origin) by ``radius``; one point gives that start value itself.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    m = pts.mean(axis=0)
    n = float(np.hypot(*m))
    c0 = m + radius * m / n if n > 1e-12 else m
    if pts.shape[0] < 2 or radius <= 0.0:
        return c0
    c = c0.copy()
    for _ in range(iterations):
        d = pts - c
        dist = np.hypot(d[:, 0], d[:, 1])
        dist = np.where(dist < 1e-12, 1e-12, dist)
        res = dist - radius
        J = -d / dist[:, None]
        A = J.T @ J + 1e-9 * np.eye(2)
        step = np.linalg.solve(A, -J.T @ res)
        c = c + step
        if float(np.hypot(*step)) < 1e-7:
            break
    # a diverged fit (too few points, collinear noise) falls back to the start value
    if not np.all(np.isfinite(c)) or float(np.hypot(*(c - c0))) > 2.0 * radius:
        return c0
    return np.asarray(c)


def robot_candidates(clusters: Sequence[Cluster], shroud_radius: float, margin: float) -> list[int]:
    """Indices of the clusters small enough to be another robot's shroud."""
    limit = 2.0 * shroud_radius + margin
    return [k for k, c in enumerate(clusters) if c.extent <= limit]


def _rot(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


class NeighbourTracker:
    """Keeps the identity of any number of neighbours of one robot through a run.

    Args:
        ids: robot indices of the neighbours to track. Track every other robot of the formation,
            not only graph neighbours, so teammates are not mistaken for obstacles; use the graph
            neighbours' rows in the controller.
        predicted_rel: (K, 2) their expected p_j − p_i in the robot frame (the desired formation
            p*_j − p*_i, rotated into the robot frame): the reference for re-acquiring a LOST
            neighbour, and the start prediction unless ``start_rel`` is given.
        params: tracking parameters.
        start_rel: (K, 2) their expected p_j − p_i at the start, when the robots are placed
            somewhere else than in formation (e.g. the nominal start positions); default
            ``predicted_rel``.
    """

    def __init__(
        self,
        ids: Sequence[int],
        predicted_rel: np.ndarray,
        params: TrackerParams | None = None,
        start_rel: np.ndarray | None = None,
    ):
        self.params = TrackerParams() if params is None else params
        self.ids = np.asarray(list(ids), dtype=np.int64)
        prior = np.asarray(predicted_rel, dtype=np.float64).reshape(-1, 2)
        if prior.shape[0] != self.ids.shape[0]:
            raise ValueError(f"{self.ids.shape[0]} neighbour ids but {prior.shape[0]} predicted positions")
        self.prior = prior.copy()
        start = prior if start_rel is None else np.asarray(start_rel, dtype=np.float64).reshape(-1, 2)
        if start.shape != prior.shape:
            raise ValueError(f"start_rel must be {prior.shape}, got {start.shape}")
        self.start = start.copy()
        self.reset()

    @classmethod
    def from_formation(
        cls,
        robot: int,
        neighbours: Sequence[int],
        desired: np.ndarray,
        heading: float = 0.0,
        params: TrackerParams | None = None,
        start: np.ndarray | None = None,
    ) -> NeighbourTracker:
        """A tracker for ``robot`` whose predictions are the desired offsets p*_j − p*_i.

        Args:
            desired: (N, 2) desired positions of the formation in the world frame.
            heading: the robot's initial yaw in rad (world → robot frame rotation).
            start: (N, 2) expected start positions (world frame) when they differ from the
                formation; they give the start prediction.
        """
        d = np.asarray(desired, dtype=np.float64)
        nb = list(neighbours)
        rel = d[nb] - d[robot] if nb else np.zeros((0, 2))
        start_rel = None
        if start is not None:
            s0 = np.asarray(start, dtype=np.float64)
            start_rel = (s0[nb] - s0[robot] if nb else np.zeros((0, 2))) @ _rot(heading)
        return cls(nb, rel @ _rot(heading), params, start_rel)  # row-vector form of R(−heading)·v

    @property
    def size(self) -> int:
        return int(self.ids.shape[0])

    def reset(self) -> None:
        """Back to the start: every neighbour LOST (not yet seen) at its start prediction."""
        k = self.size
        self.est = self.start.copy()
        self.vel = np.zeros((k, 2))
        self.states = np.full(k, int(NeighbourState.LOST), dtype=np.int64)
        self.misses = np.full(k, self.params.lost_after, dtype=np.int64)
        self.seen = np.zeros(k, dtype=bool)
        self.yaw = 0.0  # accumulated own rotation since the start (rotates the prior)
        self.hyp = empty_table(k)  # identification hypotheses / anchors (reference.identity)

    def _move(
        self, own_motion: Sequence[float] | np.ndarray | None, neighbour_motion: np.ndarray | None = None
    ) -> np.ndarray:
        """Apply the robot's own motion (dx, dy, dyaw in the previous robot frame) and, when given,
        the neighbours' own (K, 2) displacements (previous robot frame); returns the previous
        estimates expressed in the new frame."""
        if neighbour_motion is None:
            est = self.est
        else:  # a row with a NaN: that robot told nothing
            est = self.est + np.where(np.isnan(neighbour_motion).any(axis=1)[:, None], 0.0, neighbour_motion)
        if own_motion is None:
            return np.array(est, dtype=np.float64)
        dx, dy, dyaw = (float(v) for v in own_motion)
        inv = _rot(dyaw)  # rows @ R(dyaw) = R(−dyaw) applied to each row
        self.vel = self.vel @ inv
        self.yaw += dyaw
        return np.asarray((est - np.array([dx, dy])) @ inv)

    def update(
        self,
        clusters: Sequence[Cluster],
        own_motion: Sequence[float] | np.ndarray | None = None,
        candidates: Sequence[int] | None = None,
        neighbour_motion: np.ndarray | None = None,
    ) -> NeighbourEstimate:
        """Associate this scan's clusters with the neighbours.

        Args:
            clusters: the scan's clusters (:func:`~omniform.perception.clustering.cluster_scan`).
            own_motion: the robot's displacement (dx, dy) and rotation dyaw since the previous scan,
                in the previous robot frame (odometry); without it neighbours are predicted with
                their relative velocity only.
            candidates: indices of robot-candidate clusters; by default :func:`robot_candidates`.
            neighbour_motion: (K, 2) each neighbour's displacement since the previous scan from its
                own odometry (broadcast over the network), in the previous robot frame. Without it
                a neighbour occluded for a while is kept where it was last seen (moved by the robot's
                own motion only), which drifts away from it by the formation's speed times the
                occlusion time; a LOST track then re-acquires whatever small cluster lies near that
                stale point — in a field of obstacles often the partly hidden arc of an obstacle.
                A NaN row: that robot told nothing (no graph neighbour, or no broadcast heard).
        """
        p = self.params
        k = self.size
        nm = None
        if neighbour_motion is not None:
            nm = np.asarray(neighbour_motion, dtype=np.float64).reshape(-1, 2)
            if nm.shape[0] != k:
                raise ValueError(f"neighbour_motion must be ({k}, 2), got {nm.shape}")
        told = np.zeros(k, dtype=bool) if nm is None else np.asarray(~np.isnan(nm).any(axis=1), dtype=bool)
        moved = self._move(own_motion, nm)
        step = self.vel.copy()
        norm = np.hypot(step[:, 0], step[:, 1])
        over = norm > p.max_step
        step[over] *= (p.max_step / norm[over])[:, None]
        pred = moved + step
        prior_now = self.prior @ _rot(self.yaw)
        # dead-reckoned from the neighbour's own odometry, a seen track's stale estimate is where
        # it is; the formation prior would re-acquire any small cluster near the desired offset
        # even when the formation is bent around an obstacle
        prior_now = np.where((told & self.seen)[:, None], moved, prior_now)

        if candidates is None:
            cand = robot_candidates(clusters, p.shroud_radius, p.margin)
        else:
            cand = list(candidates)
        fits = [fit_known_circle(clusters[c].points, p.shroud_radius) for c in cand]
        centres = np.array(fits).reshape(-1, 2)
        matched = np.full(k, -1, dtype=np.int64)  # index into cand
        taken = np.zeros(len(cand), dtype=bool)

        active = np.flatnonzero(self.states != NeighbourState.LOST)
        acquire = p.recover_gate if p.acquire_gate is None else p.acquire_gate
        # a track never seen is looked for near its start prediction only with a positive gate
        lost = np.flatnonzero((self.states == NeighbourState.LOST) & (self.seen | (acquire > 0.0)))
        lost_gate = np.where(self.seen[lost], p.recover_gate, acquire)
        for rows, refs, gate in (
            (active, [pred], np.full(active.size, p.gate)),
            (lost, [moved, prior_now], lost_gate),
        ):
            free = np.flatnonzero(~taken)
            if rows.size == 0 or free.size == 0:
                continue
            cost = np.full((rows.size, free.size), np.inf)
            for ref in refs:
                diff = ref[rows][:, None, :] - centres[free][None, :, :]
                cost = np.minimum(cost, np.hypot(diff[..., 0], diff[..., 1]))
            feasible = cost <= gate[:, None]
            if not feasible.any():
                continue
            r_idx, c_idx = linear_sum_assignment(np.where(feasible, cost, _INFEASIBLE))
            for a, b in zip(r_idx, c_idx, strict=True):
                if feasible[a, b]:
                    matched[rows[a]] = free[b]
                    taken[free[b]] = True
        own = None if own_motion is None else np.asarray(own_motion, dtype=np.float64).reshape(3)
        nm_rows = np.zeros((k, 2)) if nm is None else nm
        if p.identify_gate > 0.0:
            unknown = np.flatnonzero((self.states == NeighbourState.LOST) & ~self.seen & told & (matched < 0))
            identify(p, unknown, self.hyp, own, nm_rows, centres, taken, matched)
        verify(p, self.hyp, self.states, self.seen, self.misses, told, own, nm_rows, centres, matched)

        new_states = np.empty(k, dtype=np.int64)
        cluster_of = np.full(k, -1, dtype=np.int64)
        for j in range(k):
            if matched[j] >= 0:
                meas = centres[matched[j]]
                if self.states[j] != NeighbourState.LOST:
                    disp = meas - moved[j]
                    self.vel[j] = (1.0 - p.velocity_gain) * self.vel[j] + p.velocity_gain * disp
                else:
                    self.vel[j] = 0.0
                was_lost = self.states[j] == NeighbourState.LOST and self.seen[j]
                new_states[j] = NeighbourState.RECOVERED if was_lost else NeighbourState.TRACKED
                if told[j] and self.states[j] != NeighbourState.LOST:
                    # dead-reckoned by both odometries, the previous estimate is a prior as good as
                    # a measurement: blending them averages the range noise over scans
                    self.est[j] = moved[j] + p.odometry_gain * (meas - moved[j])
                else:
                    self.est[j] = meas
                self.misses[j] = 0
                self.seen[j] = True
                cluster_of[j] = cand[matched[j]]
            else:
                self.misses[j] += 1
                if self.misses[j] >= p.lost_after:
                    new_states[j] = NeighbourState.LOST
                    self.est[j] = moved[j]  # stale: only the robot's own (known) motion applied
                    self.vel[j] = 0.0
                else:
                    new_states[j] = NeighbourState.COASTING
                    self.est[j] = pred[j]
                    self.vel[j] *= 0.5
        self.states = new_states
        valid = new_states != NeighbourState.LOST
        return NeighbourEstimate(
            ids=self.ids.copy(),
            rel=self.est.copy(),
            valid=valid,
            states=new_states.copy(),
            cluster=cluster_of,
            misses=self.misses.copy(),
        )

"""Neighbour detection and tracking from one robot's scan clusters, in the robot's own frame (compiled).

A neighbour is seen as an arc of its lidar shroud (a cylinder of known radius). Per scan
(:func:`track_neighbours`):

1. *Prediction* (:func:`_predict`): every track's last estimate is moved into the new robot frame
   by the robot's own motion (odometry, when given) and by the neighbour's broadcast displacement
   (when it told one), then advanced by its smoothed per-scan displacement (capped at ``max_step``).
2. *Candidates* (:func:`_candidates`): clusters that fit a small circle (extent ≤ 2·shroud radius +
   margin); each one's centre is the least-squares circle of the known radius (:func:`known_circle`).
3. *Association* (:func:`_associate`): candidates are assigned to the active tracks' predictions
   by minimum total distance (:func:`assign`) inside ``gate``; LOST tracks are re-acquired
   afterwards from the remaining candidates near their stale estimate or their formation prior,
   inside ``recover_gate`` (a neighbour never seen yet uses ``acquire_gate``, around its start
   prediction); a teammate never seen that broadcasts its odometry is identified by its motion
   (:mod:`omniform.perception.identify`).
4. *State* (:func:`_update_tracks`): a neighbour unmatched for fewer than ``lost_after`` scans is
   COASTING (its prediction is reported, still valid), then LOST (its last estimate is kept as a
   stale value, not valid), and RECOVERED on the scan it is matched again.

Track arrays of one robot, updated in place: prior/est/vel (T, 2) in m (per scan for vel),
states/misses/seen (T,), yaw (1,) the accumulated own rotation since the start (rad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.perception.assignment import assign
from omniform.perception.identify import identify, verify
from omniform.perception.outline import mean_point
from omniform.perception.params import (
    TP_ACQUIRE,
    TP_GATE,
    TP_ID_GATE,
    TP_LOST_AFTER,
    TP_MARGIN,
    TP_MAX_STEP,
    TP_ODO_GAIN,
    TP_RECOVER,
    TP_SHROUD,
    TP_VGAIN,
    NeighbourState,
)
from omniform.perception.registration import prior_shift

__all__ = ["assign", "known_circle", "track_neighbours"]

LOST = int(NeighbourState.LOST)
TRACKED = int(NeighbourState.TRACKED)
COASTING = int(NeighbourState.COASTING)
RECOVERED = int(NeighbourState.RECOVERED)
_INFEASIBLE = 1e9


@njit(cache=True, nogil=True, error_model="numpy")
def known_circle(pts: np.ndarray, radius: float, iterations: int) -> tuple[float, float]:
    """Centre (x, y) of the circle of known ``radius`` that best fits ``pts`` (n, 2) (robot frame, m).

    Gauss–Newton on the residuals ‖p_k − c‖ − radius, started from the mean point pushed outward
    (away from the sensor at the origin) by ``radius``; one point gives that start value itself.
    """
    n = pts.shape[0]
    mx, my = mean_point(pts, 0, n - 1)
    nm = math.hypot(mx, my)
    c0x = mx
    c0y = my
    if nm > 1e-12:
        c0x = mx + radius * mx / nm
        c0y = my + radius * my / nm
    if n < 2 or radius <= 0.0:
        return c0x, c0y
    cx = c0x
    cy = c0y
    for _ in range(iterations):
        # normal equations of the residuals ‖p_k − c‖ − r: A = JᵀJ + 1e-9 I, g = −Jᵀres
        a11 = 1e-9
        a12 = 0.0
        a22 = 1e-9
        g1 = 0.0
        g2 = 0.0
        for k in range(n):
            dx = pts[k, 0] - cx
            dy = pts[k, 1] - cy
            # one square root and one division per return (hypot and two divisions cost 3x)
            inv = 1.0 / math.sqrt(max(dx * dx + dy * dy, 1e-24))
            res = (dx * dx + dy * dy) * inv - radius
            jx = -dx * inv
            jy = -dy * inv
            a11 += jx * jx
            a12 += jx * jy
            a22 += jy * jy
            g1 -= jx * res
            g2 -= jy * res
        det = a11 * a22 - a12 * a12
        sx = (a22 * g1 - a12 * g2) / det
        sy = (a11 * g2 - a12 * g1) / det
        cx += sx
        cy += sy
        if sx * sx + sy * sy < 1e-14:
            break
    # a diverged fit falls back to the start value
    if not (math.isfinite(cx) and math.isfinite(cy)) or math.hypot(cx - c0x, cy - c0y) > 2.0 * radius:
        return c0x, c0y
    return cx, cy


@njit(cache=True, nogil=True, error_model="numpy")
def _small(pts: np.ndarray, limit: float) -> bool:
    """Whether no two points are farther apart than ``limit`` (cluster extent ≤ limit).

    The bounding box decides most clusters without the O(n²) pairs, with the same answer to the
    bit: no pair is farther apart than the box's diagonal, and the box's wider side is the x or y
    distance of a pair (rounding is monotonic, so the computed squares keep these orders)."""
    n = pts.shape[0]
    lim2 = limit * limit
    if n == 0:
        return True
    x0 = x1 = pts[0, 0]
    y0 = y1 = pts[0, 1]
    for a in range(1, n):
        x0 = min(x0, pts[a, 0])
        x1 = max(x1, pts[a, 0])
        y0 = min(y0, pts[a, 1])
        y1 = max(y1, pts[a, 1])
    w = x1 - x0
    h = y1 - y0
    if w * w > lim2 or h * h > lim2:
        return False
    if w * w + h * h <= lim2:
        return True
    for a in range(n):
        for b in range(a + 1, n):
            dx = pts[a, 0] - pts[b, 0]
            dy = pts[a, 1] - pts[b, 1]
            if dx * dx + dy * dy > lim2:
                return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def _match(
    rows: np.ndarray, refs: np.ndarray, n_refs: int, gates: np.ndarray, centres: np.ndarray,
    taken: np.ndarray, matched: np.ndarray,
) -> None:
    """Gated minimum-cost association of track rows to the free candidate centres (in place).

    refs: (n_refs, T, 2) reference positions per track; the cost is the smallest distance to any.
    """
    nr = rows.shape[0]
    nc = centres.shape[0]
    if nr == 0 or nc == 0:
        return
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


@njit(cache=True, nogil=True, error_model="numpy")
def _predict(
    tp: np.ndarray, est: np.ndarray, vel: np.ndarray, yaw: np.ndarray, motion: np.ndarray,
    has_motion: bool, nbr_motion: np.ndarray, has_nbr_motion: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage 1: ``(moved, pred, told)``: the estimates in the new robot frame (T, 2), the
    predictions (T, 2) and whether each neighbour broadcast its displacement (T,). Rotates ``vel``
    and accumulates ``yaw`` by the own rotation motion[2] (in place)."""
    T = est.shape[0]
    both = np.empty((2, T, 2))
    moved = both[0]
    pred = both[1]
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
        if told[t]:  # the neighbour's own displacement, dead-reckoned
            ex += nbr_motion[t, 0]
            ey += nbr_motion[t, 1]
        moved[t, 0] = ex * c + ey * s
        moved[t, 1] = -ex * s + ey * c
    for t in range(T):
        sx = vel[t, 0]
        sy = vel[t, 1]
        nrm = math.hypot(sx, sy)
        if nrm > tp[TP_MAX_STEP]:
            sx *= tp[TP_MAX_STEP] / nrm
            sy *= tp[TP_MAX_STEP] / nrm
        pred[t, 0] = moved[t, 0] + sx
        pred[t, 1] = moved[t, 1] + sy
    return moved, pred, told


@njit(cache=True, nogil=True, error_model="numpy")
def _candidates(pts: np.ndarray, start: np.ndarray, nc: int, tp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2: ``(cand, centres)``: the clusters small enough to be a shroud (n_cand,) and their
    known-radius circle centres (n_cand, 2); cluster k is pts[start[k]:start[k + 1]]."""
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
    return cand[:n_cand], centres


@njit(cache=True, nogil=True, error_model="numpy")
def _prior_offset(
    tp: np.ndarray, rot: np.ndarray, states: np.ndarray, seen: np.ndarray, moved: np.ndarray,
    pred: np.ndarray, centres: np.ndarray,
) -> tuple[float, float]:
    """The robot's own placement error as it shifts every start prediction ``rot`` (T, 2) (robot
    frame; zero when no track uses the prior, ``acquire_gate`` 0):
    :func:`omniform.perception.registration.prior_shift`."""
    T = states.shape[0]
    unseen = np.zeros(T, dtype=np.bool_)
    for t in range(T):
        unseen[t] = states[t] == LOST and not seen[t]
    if tp[TP_ACQUIRE] <= 0.0 or not unseen.any():
        return 0.0, 0.0
    now = np.empty((T, 2))
    for t in range(T):
        src = pred if states[t] != LOST else moved
        now[t, 0] = src[t, 0]
        now[t, 1] = src[t, 1]
    return prior_shift(rot, unseen, seen, now, centres, 0.5 * tp[TP_ACQUIRE])


@njit(cache=True, nogil=True, error_model="numpy")
def _associate(
    tp: np.ndarray, prior: np.ndarray, states: np.ndarray, seen: np.ndarray, yaw: np.ndarray,
    moved: np.ndarray, pred: np.ndarray, told: np.ndarray, centres: np.ndarray, hyp: np.ndarray,
    motion: np.ndarray, has_motion: bool, nbr_motion: np.ndarray,
) -> np.ndarray:
    """Stage 3: (T,) the candidate matched to each track, −1 for none: the active tracks first
    (near their prediction), then the LOST ones from what is left (near the dead-reckoned
    estimate, or the formation prior rotated by the accumulated yaw; a track never seen only with
    ``acquire_gate`` > 0), then the never-seen teammates that told their motion are identified by
    it (:func:`omniform.perception.identify.identify`, with ``identify_gate`` > 0)."""
    T = states.shape[0]
    matched = -np.ones(T, dtype=np.int64)
    taken = np.zeros(centres.shape[0], dtype=np.bool_)
    n_act = 0
    n_lost = 0
    for t in range(T):
        if states[t] != LOST:
            n_act += 1
        elif seen[t] or tp[TP_ACQUIRE] > 0.0:
            n_lost += 1
    rows = np.empty(n_act + n_lost, dtype=np.int64)
    act = rows[:n_act]
    lost = rows[n_act:]
    gates = np.full(n_act + n_lost, tp[TP_GATE])
    gate_act = gates[:n_act]
    gate_lost = gates[n_act:]
    a = 0
    b = 0
    for t in range(T):
        if states[t] != LOST:
            act[a] = t
            a += 1
        elif seen[t] or tp[TP_ACQUIRE] > 0.0:
            lost[b] = t
            gate_lost[b] = tp[TP_RECOVER] if seen[t] else tp[TP_ACQUIRE]
            b += 1
    refs = np.empty((3, T, 2))  # [pred] for active tracks, [moved, prior_now] for lost ones; rot
    refs[0] = pred
    _match(act, refs, 1, gate_act, centres, taken, matched)
    # the start predictions in the current robot frame, shifted by the robot's own placement error
    cy = math.cos(yaw[0])
    sy = math.sin(yaw[0])
    rot = refs[2]
    for t in range(T):
        rot[t, 0] = prior[t, 0] * cy + prior[t, 1] * sy
        rot[t, 1] = -prior[t, 0] * sy + prior[t, 1] * cy
    dx, dy = _prior_offset(tp, rot, states, seen, moved, pred, centres)
    for t in range(T):
        refs[0, t, 0] = moved[t, 0]
        refs[0, t, 1] = moved[t, 1]
        if told[t] and seen[t]:
            # dead-reckoned from the neighbour's own odometry, a seen track's stale estimate is
            # where it is; the formation prior would re-acquire any small cluster near the desired
            # offset even when the formation is bent around an obstacle
            refs[1, t, 0] = moved[t, 0]
            refs[1, t, 1] = moved[t, 1]
        else:
            refs[1, t, 0] = rot[t, 0] + dx
            refs[1, t, 1] = rot[t, 1] + dy
    _match(lost, refs, 2, gate_lost, centres, taken, matched)
    if tp[TP_ID_GATE] > 0.0:
        n_id = 0
        unknown = np.empty(T, dtype=np.int64)
        for t in range(T):
            if states[t] == LOST and not seen[t] and told[t] and matched[t] < 0:
                unknown[n_id] = t
                n_id += 1
        if n_id > 0:
            identify(tp, unknown[:n_id], hyp, motion, has_motion, nbr_motion, centres, taken, matched)
    return matched


@njit(cache=True, nogil=True, error_model="numpy")
def _update_tracks(
    tp: np.ndarray, matched: np.ndarray, cand: np.ndarray, centres: np.ndarray, moved: np.ndarray,
    pred: np.ndarray, told: np.ndarray, est: np.ndarray, vel: np.ndarray, states: np.ndarray,
    misses: np.ndarray, seen: np.ndarray, cluster_of: np.ndarray, is_robot: np.ndarray,
) -> None:
    """Stage 4: new estimates, velocities and states of every track (in place); ``cluster_of`` (T,)
    the matched cluster or −1, ``is_robot`` (nc,) marks the matched clusters."""
    g = tp[TP_VGAIN]
    for t in range(states.shape[0]):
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
            if told[t] and states[t] != LOST:
                # dead-reckoned by both odometries, the previous estimate is a prior as good as a
                # measurement: blending them averages the range noise over scans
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
                est[t, 0] = moved[t, 0]  # stale: only the known motions applied
                est[t, 1] = moved[t, 1]
                vel[t, 0] = 0.0
                vel[t, 1] = 0.0
            else:
                states[t] = COASTING
                est[t, 0] = pred[t, 0]
                est[t, 1] = pred[t, 1]
                vel[t, 0] *= 0.5
                vel[t, 1] *= 0.5


@njit(cache=True, nogil=True, error_model="numpy")
def track_neighbours(
    pts: np.ndarray, start: np.ndarray, nc: int, tp: np.ndarray,
    prior: np.ndarray, est: np.ndarray, vel: np.ndarray, states: np.ndarray, misses: np.ndarray,
    seen: np.ndarray, yaw: np.ndarray, motion: np.ndarray, has_motion: bool,
    nbr_motion: np.ndarray, has_nbr_motion: bool, cluster_of: np.ndarray, hyp: np.ndarray,
) -> np.ndarray:
    """One scan's neighbour tracking (the module's four stages); returns (nc,) bool, the clusters
    matched to a neighbour (robots, not obstacles).

    Args:
        pts: (f, 2) the clustered returns in scan order (robot frame, m); cluster k is
            pts[start[k]:start[k + 1]], nc clusters.
        tp: tracking parameters (``TP_*`` positions).
        prior, est, vel, states, misses, seen, yaw: the robot's T tracks (module docstring).
        motion: (3,) dx, dy, dyaw since the previous scan in the previous robot frame (if has_motion).
        nbr_motion: (T, 2) the tracked robots' broadcast displacements since the previous scan,
            previous robot frame, a NaN row = told nothing (if has_nbr_motion).
        cluster_of: (T,) output, the matched cluster per track, −1 if none.
        hyp: (T, HYP_SLOTS, 4) the identification hypotheses of the never-seen tracks
            (:mod:`omniform.perception.identify`), updated in place.
    """
    moved, pred, told = _predict(tp, est, vel, yaw, motion, has_motion, nbr_motion, has_nbr_motion)
    cand, centres = _candidates(pts, start, nc, tp)
    matched = _associate(tp, prior, states, seen, yaw, moved, pred, told, centres, hyp, motion, has_motion,
                         nbr_motion)
    verify(tp, hyp, states, seen, misses, told, motion, has_motion, nbr_motion, centres, matched)
    is_robot = np.zeros(nc, dtype=np.bool_)
    _update_tracks(tp, matched, cand, centres, moved, pred, told, est, vel, states, misses, seen,
                   cluster_of, is_robot)
    return is_robot

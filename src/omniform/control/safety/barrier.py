"""Braking-distance barriers for one robot, from the obstacle points and teammates it senses.

Gap and closing speed. For a sensed obstacle boundary point q (row ``p_i − q`` of ``away``) let
n = (p_i − q)/‖p_i − q‖ (unit, from the obstacle toward the robot), the gap
d = ‖p_i − q‖ − r − margin − δ − τ_e·ĉ (r the body radius, δ the actuator profile's allowance,
``params.profile_allowance``, τ_e ``escape_time``) and, for a command u with the obstacle moving
at the estimated velocity w (``control.safety.tracking``, E2), the closing speed c = −n·u + ĉ with
ĉ = max(n·w, 0): only an approach counts, so an estimation error never loosens the barrier
against a static obstacle; τ_e·ĉ keeps room to get out of an approaching obstacle's way. For a
teammate j (row ``p_i − p_j`` of ``robots``) d = ‖p_i − p_j‖ − 2r − margin − δ and ĉ_j = n·w_j
(its own part of the closing speed, either sign).

Braking distance (the DWA's admissibility, ``control/dwa.py``): a command is held for T (the
control period plus latency) before the next one can brake, and the barrier counts on braking at
a = β·a_max·cos(π/K) — the acceleration the inscribed K-gon allows in every direction, of which
the share β (``braking_share``) goes to any one barrier, so that several barriers whose normals
lie within a cone of half-angle arccos β (a corner) can be braked for at once. From closing speed
c ≥ 0 the robot needs

    b(c) = c·T + c²/(2a)                                                        (B1)

and the barrier function is h = d − b(max(c, 0)) (m): h ≥ 0 means the robot can still stop
outside the margin. The allowed closing speed at gap d ≥ 0 is the inverse of (B1),

    s(d) = 2d / (T + √(T² + 2d/a))                                              (B2)

(the root of s·T + s²/(2a) = d, written without cancellation); inside the margin (d < 0) the
robot must move out, s(d) = max(d/T, −a·T/2): continuous and C¹ at d = 0 (slope 1/T), and asking
for no more outward speed than a robot at rest reaches within one period.

Constraints (half-planes A·u ≤ β in the command u, A = −n):

* obstacle point:  −n·u ≤ s(d) − ĉ                                               (B3)
* teammate:        −n·u ≤ min(σ·s(d) + max(−ĉ_j, 0), s(d) − ĉ_j)                 (B4)

(B4) is the reciprocal share σ (``controller.safety.share``) of the pair's closing speed: with
σ ≤ ½ two robots that both run the filter keep −n·(u_i − u_j) ≤ s(d) together; a teammate seen
moving away (ĉ_j < 0) adds its receding speed to the robot's allowance, so a robot following a
teammate in formation is not slowed while the two do not close (the teammate's own (B4) then sees
the follower's approach as its ĉ and keeps its part to s(d) minus it). The second term makes a
robot take the rest when a teammate is seen to take more than its share (one that does not run
the filter, or brakes), as far as its estimate of ĉ_j goes.

* payload edge (with a payload only): ê·u ≤ σ·s(b − ‖e_ij‖) + ê·(v_i + v_j)/2           (B5)

for every graph neighbour j, e_ij the edge's error from the formation's shape and b the bound
under which the payload cannot drop (:func:`edge_rows`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.tracking import QX, QY, WX, WY, slot

# columns of one barrier row of the constraint table (C, ROW_SIZE)
# (SOFT: 1 for the rows the least-violation fallback relaxes first, ``filter.least_violation``:
# an obstacle point seen approaching, ĉ > ``MOVING_SPEED``, and the payload's edge bound (B5);
# INV_SHARE 0 marks a (B5) row, which is no collision barrier: ``least_barrier`` leaves it out)
AX, AY, BETA, GAP, CLOSING, INV_SHARE, USED, SOFT = range(8)
ROW_SIZE = 8
#: an obstacle point counts as approaching above this ĉ (m/s): above the estimate's noise for a
#: static obstacle in a scan (≤ 0.01 m/s measured), below the slowest walker of the safety
#: Monte-Carlo (0.1 m/s)
MOVING_SPEED = 0.05


@njit(cache=True, inline="always", error_model="numpy")
def braking_distance(c: float, t: float, a: float) -> float:
    """b(c) = c·T + c²/(2a) (B1) for closing speed c ≥ 0 (m/s), held T s, braking at a m/s²; 0 for
    c ≤ 0 (m)."""
    if c <= 0.0:
        return 0.0
    return c * t + c * c / (2.0 * a)


@njit(cache=True, inline="always", error_model="numpy")
def allowed_speed(d: float, t: float, a: float) -> float:
    """s(d) (B2): the largest closing speed (m/s) from which the robot stops within gap d (m), for a
    command held t s and braking at a m/s²; for d < 0, max(d/t, −a·t/2) (move out)."""
    if d >= 0.0:
        return 2.0 * d / (t + math.sqrt(t * t + 2.0 * d / a))
    return max(d / t, -0.5 * a * t)


@njit(cache=True, inline="always", error_model="numpy")
def effective_limits(prm: np.ndarray) -> tuple[float, float, float]:
    """(a_b, T, V_eff): the deceleration the barrier counts on (m/s²: ``braking_share`` of what the
    inscribed acceleration K-gon can command in every direction, a·cos(π/K)), the hold time T
    (period + latency, s) and the speed the inscribed speed K-gon allows in every direction
    (V·cos(π/K), m/s)."""
    shrink = prm[S.INNER]
    return prm[S.A_MAX] * shrink * prm[S.BRAKING], prm[S.DELAY], prm[S.V_MAX] * shrink


@njit(cache=True, inline="always", error_model="numpy")
def _put_row(
    rows: np.ndarray, c: int, nx: float, ny: float, beta: float, d: float, chat: float, inv_share: float,
    v_max: float, soft: bool,
) -> None:
    rows[c, AX] = -nx
    rows[c, AY] = -ny
    rows[c, BETA] = beta
    rows[c, GAP] = d
    rows[c, CLOSING] = chat
    rows[c, INV_SHARE] = inv_share
    rows[c, SOFT] = 1.0 if soft else 0.0
    # a bound at or above the speed limit cannot cut the speed polygon (|n·u| ≤ ‖u‖ ≤ V): leave it out
    # of the QP, keep it for the least barrier value
    rows[c, USED] = 1.0 if beta < v_max else 0.0


@njit(cache=True, inline="always", error_model="numpy")
def barrier_rows(
    i: int,
    away: np.ndarray,
    n_away: np.ndarray,
    robots: np.ndarray,
    n_robots: np.ndarray,
    tracked: np.ndarray,
    rows: np.ndarray,
    prm: np.ndarray,
) -> int:
    """Robot i's barrier half-planes (B3) for its obstacle points, then (B4) for its teammates.

    Args:
        i: the robot.
        away: (R, M, 2) p_i − q (m); n_away: (R,) valid rows.
        robots: (R, R', 2) p_i − p_j (m); n_robots: (R,) valid rows.
        tracked: (R, state_size(M, R')) the state table :func:`control.safety.tracking.track` has
            written row i of this step into: the velocities of the points (m/s, world axes).
        rows: (≥ M + R', ROW_SIZE) output: −n, the bound β, the gap d, ĉ, 1/σ (1 for obstacles),
            whether the row can cut the speed polygon, and whether it is an obstacle point seen
            approaching (ĉ > ``MOVING_SPEED``).
        prm: safety parameter vector (``control.safety.params``).

    Returns:
        The number of rows written. A point at the robot's centre (no direction) gives no row, nor
        one whose gap to the body is beyond ``controller.safety.range`` (the fused kernel's ideal
        sensing does not pass those; a scan does, and the velocity estimated for a far point seen at a
        grazing angle — the closest point of its cluster jumping between two faces of a corner — is
        no measurement worth braking for: it is beyond every braking distance the range covers).
    """
    a, t, _ = effective_limits(prm)
    v_max = prm[S.V_MAX]
    r = prm[S.RADIUS]
    margin = prm[S.MARGIN] + prm[S.ALLOWANCE]
    share = prm[S.SHARE]
    reach = prm[S.RANGE]
    m = away.shape[1]
    c = 0
    for k in range(min(n_away[i], m)):
        dist = math.sqrt(away[i, k, 0] ** 2 + away[i, k, 1] ** 2)
        if dist <= 1e-12 or dist - r > reach:
            continue
        nx = away[i, k, 0] / dist
        ny = away[i, k, 1] / dist
        o = slot(m, k, False)
        chat = max(nx * tracked[i, o + WX] + ny * tracked[i, o + WY], 0.0)
        d = dist - r - margin - prm[S.ESCAPE] * chat
        _put_row(rows, c, nx, ny, allowed_speed(d, t, a) - chat, d, chat, 1.0, v_max, chat > MOVING_SPEED)
        c += 1
    for k in range(min(n_robots[i], robots.shape[1])):
        dist = math.sqrt(robots[i, k, 0] ** 2 + robots[i, k, 1] ** 2)
        if dist <= 1e-12 or dist - 2.0 * r > reach:
            continue
        nx = robots[i, k, 0] / dist
        ny = robots[i, k, 1] / dist
        d = dist - 2.0 * r - margin
        o = slot(m, k, True)
        chat = nx * tracked[i, o + WX] + ny * tracked[i, o + WY]
        s = allowed_speed(d, t, a)
        _put_row(
            rows, c, nx, ny, min(share * s + max(-chat, 0.0), s - chat), d, chat, 1.0 / share, v_max, False
        )
        c += 1
    return c


@njit(cache=True, inline="always", error_model="numpy")
def least_barrier(rows: np.ndarray, n: int, ux: float, uy: float, prm: np.ndarray) -> float:
    """min over the rows of h = d − b(c_eff) (m) for command u (m/s), +inf without rows.

    c_eff is the closing speed a row limits: −n·u + ĉ for an obstacle (B3),
    max((−n·u − max(−ĉ_j, 0))/σ, −n·u + ĉ_j) for a teammate (B4); h ≥ 0 exactly where the command
    keeps the row with d ≥ 0.
    """
    a, t, _ = effective_limits(prm)
    h = math.inf
    for k in range(n):
        if rows[k, INV_SHARE] == 0.0:
            continue  # a payload edge row (B5)
        own = rows[k, AX] * ux + rows[k, AY] * uy
        # an obstacle row has 1/σ = 1 and ĉ ≥ 0: the second term
        recede = max(-rows[k, CLOSING], 0.0)
        ceff = max((own - recede) * rows[k, INV_SHARE], own + rows[k, CLOSING])
        h = min(h, rows[k, GAP] - braking_distance(ceff, t, a))
    return h


@njit(cache=True, inline="always", error_model="numpy")
def _neighbour_velocity(
    i: int, k: int, qx: float, qy: float, vel: np.ndarray, nbr: np.ndarray, m: int, n_robots: np.ndarray,
    tracked: np.ndarray, match2: float,
) -> tuple[float, float, bool]:
    """Robot i's graph neighbour k's velocity (m/s): its own measured one as it broadcasts it
    (``vel[nbr[i, k]]``) where the table has it, else that of the teammate row the filter tracks at
    (qx, qy) (its relayed velocity, or the estimate); (0, 0, False) when neither has it."""
    if k < nbr.shape[1]:
        j = nbr[i, k]
        if 0 <= j < vel.shape[0] and math.isfinite(vel[j, 0]) and math.isfinite(vel[j, 1]):
            return vel[j, 0], vel[j, 1], True
    jb = -1
    best = match2
    for r in range(n_robots[i]):
        o = slot(m, r, True)
        e2 = (tracked[i, o + QX] - qx) ** 2 + (tracked[i, o + QY] - qy) ** 2
        if e2 <= best:
            best = e2
            jb = r
    if jb < 0:
        return 0.0, 0.0, False
    o = slot(m, jb, True)
    return tracked[i, o + WX], tracked[i, o + WY], True


@njit(cache=True, inline="always", error_model="numpy")
def edge_rows(
    i: int,
    odom: np.ndarray,
    vel: np.ndarray,
    vx: float,
    vy: float,
    form: tuple[Any, ...],
    m: int,
    n_robots: np.ndarray,
    tracked: np.ndarray,
    rows: np.ndarray,
    c: int,
    prm: np.ndarray,
) -> int:
    """Robot i's payload edge rows (B5) after row c, one per graph neighbour j it sees; the new row
    count (c itself without a payload: ``EDGE_BOUND`` 0).

    With the edge error e_ij = (p_i − p_j) − A(p*_i − p*_j) (A the formation's shape along the
    reference, ``control.reference.path_shape``) kept within b = ``EDGE_BOUND``
    (``config.payload.edge_error_bound``) on every edge, no supporting robot is farther than the
    support margin δ from its place under the payload's rigid fit (docs/transport.md). e_ij changes
    at u_i − u_j; with m = (v_i + v_j)/2 and ê = e_ij/‖e_ij‖ the row is

        ê·u ≤ σ·s(b − ‖e_ij‖) + ê·m                                                       (B5)

    so two robots that both keep it (ê_ji = −ê_ij, the same m) keep ê·(u_i − u_j) ≤ s(b − ‖e_ij‖):
    the braking-distance barrier (B2) of the error; beyond b, s(0) = 0: the error must not grow.
    v_j is the neighbour's own measured velocity as it broadcasts it (``vel[nbr[i, k]]``), else
    that of the teammate row the filter tracks at p_i + (p_j − p_i) (relayed, or estimated); an
    edge with neither gets no row. (The estimate lags by 1/``velocity_gain``: with it the 0.8 m
    square oscillated at the start, its pairs braking against each other, and 14 of 4,000
    randomized episodes stalled or timed out.)

    Args:
        i: the robot; odom: (R, 2) own positions (m); vel: (R, 2) the robots' measured velocities
            (``guard``'s safety tuple); (vx, vy): robot i's (m/s).
        form: (rel (R, K, 2) p_j − p_i of the neighbour slots, valid (R, K) bool, desired_rel
            (R, K, 2) p*_j − p*_i, nbr_cnt (R,), (a, b) the shape A = [[a, −b], [b, a]], nbr (R, K)
            the neighbours' rows of ``vel`` or a (1, 0) table where it has none).
        m: width of the ``away`` table (the teammate slots' offset in ``tracked``).
        n_robots: (R,) teammate rows this step; tracked: the state table ``tracking.track`` wrote.
        rows, c: the constraint table and the rows written so far; prm: the parameter vector.
    """
    bound = prm[S.EDGE_BOUND]
    if bound <= 0.0:
        return c
    rel, valid, desired_rel, nbr_cnt, sa, sb, nbr = form
    a, t, _ = effective_limits(prm)
    cap = rows.shape[0] - 2 * int(prm[S.SIDES])
    match2 = prm[S.MATCH_DIST] * prm[S.MATCH_DIST]
    px = odom[i, 0]
    py = odom[i, 1]
    for k in range(nbr_cnt[i]):
        if c >= cap:
            break
        if not valid[i, k]:
            continue
        rx = rel[i, k, 0]
        ry = rel[i, k, 1]
        ex = sa * desired_rel[i, k, 0] - sb * desired_rel[i, k, 1] - rx
        ey = sb * desired_rel[i, k, 0] + sa * desired_rel[i, k, 1] - ry
        norm = math.sqrt(ex * ex + ey * ey)
        if norm <= 1e-12:
            continue  # no direction to bound: the error grows by at most a·T² within the step
        wx, wy, ok = _neighbour_velocity(i, k, px + rx, py + ry, vel, nbr, m, n_robots, tracked, match2)
        if not ok:
            continue
        hx = ex / norm
        hy = ey / norm
        mean = hx * 0.5 * (vx + wx) + hy * 0.5 * (vy + wy)
        # beyond the bound (the start noise) the row asks only that the error not grow: the
        # formation law itself closes it
        d = bound - norm
        beta = prm[S.SHARE] * allowed_speed(max(d, 0.0), t, a) + mean
        _put_row(rows, c, -hx, -hy, beta, d, 0.0, 0.0, prm[S.V_MAX], True)
        c += 1
    return c

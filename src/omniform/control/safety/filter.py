"""The safety filter on one robot's command: :func:`safe_command`, called from a law's per-robot step.

For robot i with nominal command u_nom and previous safe command u_prev (its state row) it solves

    min ‖u − u_nom‖²  subject to
        the barrier half-planes (B3), (B4) of every obstacle point and teammate it senses,
        u in the K-gon inscribed in ‖u‖ ≤ V                (speed limit, ``actuator.max_speed``)
        u in the K-gon inscribed in ‖u − u_prev‖ ≤ a·T      (acceleration limit over one period)

exactly (``control.safety.qp``). Inscribed polygons make the problem a true QP and keep every
answer inside the circles, so the robot can follow the commands. Without a solution it takes the
command within the limits that breaks the barriers least (:func:`least_violation`; status
``BRAKING``, or the braking velocity u_prev shortened by a·T where that breaks them less).

The acceleration limit is centred on the previous command, not on the measured velocity: the
Nexus profile (thesis §4.2.2, ``models.actuator``) maps every command below its deadzone to 0, so
from rest the commands must ramp up through the deadzone at a_max before the robot moves. The
profile also lifts a command between the deadzone and ``min_speed`` to about ``min_speed``; a
command in that band whose lifted form, as the actuator would apply it from the measured velocity
v within one period, breaks a barrier is replaced by 0 (the actuator then brakes at its limit), and
so is a braking command that lands in that band; the barrier thus holds for the velocity the robot
actually drives. A drop to 0 from below ``min_speed`` is the one step larger than a·T.

Call site (the same table conventions as ``control.reactive.step.robot_step``: every array a
table over the robots of one episode, row i read, row i of ``new_state`` written)::

    ux, uy = robot_step(i, ...)                       # the law's nominal command
    ux, uy, status, h = safe_command(i, ux, uy, odom, vel, away, n_away, robots, n_robots,
                                     robots_vel, robots_vel_known, away_static, sstate,
                                     new_sstate, rows, poly, sprm, form)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import (
    AX,
    AY,
    BETA,
    ROW_SIZE,
    SOFT,
    USED,
    barrier_rows,
    edge_rows,
    least_barrier,
)
from omniform.control.safety.profile import realise
from omniform.control.safety.qp import (
    EPS,
    inside_regular,
    keeps_regular,
    nearest_on_regular,
    regular_polygon,
    satisfies,
    solve,
)
from omniform.control.safety.tracking import FIRST, UX, UY, track
from omniform.core.jit import njit_borrowed

#: safe_command's status: u_nom kept | changed by the speed or acceleration limit only | changed by
#: a barrier | no command meets every constraint: the least-violation fallback
UNCHANGED, LIMITED, FILTERED, BRAKING = range(4)
STATUS_NAMES = ("unchanged", "limited", "filtered", "braking")

#: a barrier row counts as active at the answer within this (m/s)
ACTIVE_TOL = 1e-9

#: the least-violation fallback's bisection: resolution of the relaxation (m/s) and the doublings
#: tried when even the braking velocity's relaxation leaves the limits' polygon empty
LV_TOL = 1e-6
LV_STEPS = 8


def work_arrays(m: int, r: int, prm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The work space of :func:`safe_command` for ``away`` tables of width M and ``robots`` of R'.

    Returns:
        rows: (M + R' + 2K, ROW_SIZE) the constraint table: after a call its first rows are the
            barrier half-planes, then (where the clipping solver ran) the speed K-gon and the
            acceleration K-gon.
        poly: (2, M + R' + 2K + 1, 2) polygon buffers.
    """
    c = row_count(m, r, prm)
    return np.zeros((c, ROW_SIZE)), np.zeros((2, c + 1, 2))


@njit(cache=True, inline="always", error_model="numpy")
def row_count(m: int, r: int, prm: np.ndarray) -> int:
    """Rows of the constraint table for ``away`` width M and ``robots`` width R': the barriers of
    every point and teammate, a payload's edge rows (at most one per teammate), the two K-gons."""
    edges = r if prm[S.EDGE_BOUND] > 0.0 else 0
    return m + r + edges + 2 * int(prm[S.SIDES])


@njit(cache=True, inline="always", error_model="numpy")
def limit_rows(rows: np.ndarray, c: int, vx: float, vy: float, prm: np.ndarray) -> int:
    """Append the speed K-gon's and the acceleration K-gon's half-planes after row c; returns the
    row count. The acceleration rows are the QP's start polygon (not clipped again); the speed rows
    are skipped by the solver when the whole acceleration circle lies inside the speed K-gon."""
    k = int(prm[S.SIDES])
    inner = prm[S.INNER]
    r_acc = prm[S.A_MAX] * prm[S.PERIOD]
    v_in = prm[S.V_MAX] * inner
    speed_used = 1.0 if _speed_used(vx, vy, prm) else 0.0
    for j in range(k):
        nx = prm[S.NORMALS + 2 * j]
        ny = prm[S.NORMALS + 2 * j + 1]
        rows[c + j, AX] = nx
        rows[c + j, AY] = ny
        rows[c + j, BETA] = v_in
        rows[c + j, USED] = speed_used
        rows[c + k + j, AX] = nx
        rows[c + k + j, AY] = ny
        rows[c + k + j, BETA] = r_acc * inner + nx * vx + ny * vy
        rows[c + k + j, USED] = 0.0
    return c + 2 * k


@njit(cache=True, inline="always", error_model="numpy")
def _speed_used(vx: float, vy: float, prm: np.ndarray) -> bool:
    """Whether the acceleration circle round (vx, vy) reaches beyond the speed K-gon's inscribed
    circle (else the speed rows cannot cut and the QP leaves them out)."""
    v_in = prm[S.V_MAX] * prm[S.INNER]
    return math.sqrt(vx * vx + vy * vy) + prm[S.A_MAX] * prm[S.PERIOD] > v_in


@njit(cache=True, inline="always", error_model="numpy")
def _speed_keeps(x: float, y: float, prm: np.ndarray) -> bool:
    """Whether (x, y) keeps :func:`limit_rows`' speed rows within ``EPS`` — the rows' own test, in
    O(1) (``qp.keeps_regular``)."""
    return keeps_regular(0.0, 0.0, prm[S.V_MAX] * prm[S.INNER], prm, x, y, EPS)


@njit(cache=True, inline="always", error_model="numpy")
def _limits_keep(x: float, y: float, px: float, py: float, prm: np.ndarray) -> bool:
    """Whether (x, y) keeps every row of :func:`limit_rows` (px, py) within ``EPS``, in O(1)."""
    inner = prm[S.INNER]
    r_in = prm[S.A_MAX] * prm[S.PERIOD] * inner
    return _speed_keeps(x, y, prm) and keeps_regular(px, py, r_in, prm, x, y, EPS)


@njit(cache=True, inline="always", error_model="numpy")
def shortened(vx: float, vy: float, prm: np.ndarray) -> tuple[float, float]:
    """(vx, vy) shortened by a·T toward zero (m/s): one period of braking at the limit."""
    s = math.sqrt(vx * vx + vy * vy)
    left = s - prm[S.A_MAX] * prm[S.PERIOD]
    if left <= 0.0:
        return 0.0, 0.0
    return vx * left / s, vy * left / s


@njit(cache=True, inline="always", error_model="numpy")
def brake(vx: float, vy: float, prm: np.ndarray) -> tuple[float, float]:
    """The braking velocity: the previous velocity (vx, vy) shortened by a·T toward zero (m/s)."""
    return shortened(vx, vy, prm)


@njit(cache=True, inline="always", error_model="numpy")
def _barrier_active(rows: np.ndarray, nb: int, x: float, y: float) -> bool:
    for k in range(nb):
        if rows[k, USED] > 0.5 and rows[k, AX] * x + rows[k, AY] * y >= rows[k, BETA] - ACTIVE_TOL:
            return True
    return False


@njit_borrowed()
def safe_command(
    i: int,
    ux: float,
    uy: float,
    odom: np.ndarray,
    vel: np.ndarray,
    away: np.ndarray,
    n_away: np.ndarray,
    robots: np.ndarray,
    n_robots: np.ndarray,
    robots_vel: np.ndarray,
    robots_vel_known: np.ndarray,
    away_static: np.ndarray,
    state: np.ndarray,
    new_state: np.ndarray,
    rows: np.ndarray,
    poly: np.ndarray,
    prm: np.ndarray,
    form: tuple[Any, ...],
) -> tuple[float, float, int, float]:
    """Robot i's safe command for its nominal command (ux, uy), and its next safety state row.

    Args:
        i: the robot.
        ux, uy: the law's nominal command u_nom (m/s, world axes).
        odom: (R, 2) own positions (odometry, m); vel: (R, 2) own velocities (odometry, m/s): the
            start of the acceleration limit on the first step, and what the profile's lift is
            predicted from (where none is measured, the previous safe command).
        away: (R, M, 2) p_i − q for the obstacle boundary points q the robot senses (any shape:
            the closest points of circles, segments, polygons); n_away: (R,) valid rows.
        robots: (R, R', 2) p_i − p_j for the teammates it senses (centres); n_robots: (R,).
        robots_vel: (R, R', 2) their broadcast velocities (m/s), aligned with ``robots``;
            robots_vel_known: (R, R') bool, False where none arrived (then estimated).
        away_static: (R, M) bool, rows of ``away`` to take as static (a scan's cluster edges).
        state, new_state: (R, ``tracking.state_size(M, R')``) safety state tables (read row i,
            write row i; ``tracking.initial_state``).
        rows, poly: work space (``work_arrays``).
        prm: safety parameter vector (``control.safety.params.build_safety_params``).
        form: the graph neighbours for a payload's edge bound (``barrier.edge_rows``: rel, valid,
            desired_rel, nbr_cnt, the shape (a, b) and the neighbours' rows of ``vel``); read only
            with a payload.

    Returns:
        (u_x, u_y, status, h_min): the safe command (m/s), ``UNCHANGED`` | ``LIMITED`` |
        ``FILTERED`` | ``BRAKING``, and the least barrier value h = d − b(c) over everything
        sensed for that command (m; +inf when nothing is sensed, < 0 inside the margin or closing
        faster than the robot can brake for). A disabled filter returns u_nom unchanged.
    """
    if prm[S.ENABLED] < 0.5:
        for k in range(state.shape[1]):
            new_state[i, k] = state[i, k]
        return ux, uy, UNCHANGED, math.inf
    # on the first step the previous command is taken to be the measured velocity (rest where
    # none is measured)
    px = state[i, UX]
    py = state[i, UY]
    if state[i, FIRST] > 0.5:
        px = vel[i, 0] if math.isfinite(vel[i, 0]) and math.isfinite(vel[i, 1]) else 0.0
        py = vel[i, 1] if math.isfinite(vel[i, 0]) and math.isfinite(vel[i, 1]) else 0.0
    track(
        i, odom, away, n_away, robots, n_robots, robots_vel, robots_vel_known, away_static, state, new_state,
        prm,
    )
    vx = vel[i, 0]
    vy = vel[i, 1]
    if not (math.isfinite(vx) and math.isfinite(vy)):
        vx = px
        vy = py
    nb = barrier_rows(i, away, n_away, robots, n_robots, new_state, rows, prm)
    nb = edge_rows(i, odom, vel, vx, vy, form, away.shape[1], n_robots, new_state, rows, nb, prm)
    x, y, status = _filtered(ux, uy, px, py, rows, nb, poly, prm)
    cx, cy, dx, dy, replaced = realise(x, y, vx, vy, status == UNCHANGED, status == BRAKING, rows, nb, prm)
    if replaced and status != BRAKING:
        status = FILTERED
    # the acceleration limit of the next step is centred on the velocity this command drives
    new_state[i, UX] = dx
    new_state[i, UY] = dy
    return cx, cy, status, least_barrier(rows, nb, dx, dy, prm)


@njit(cache=True, inline="always", error_model="numpy")
def _filtered(
    ux: float, uy: float, px: float, py: float, rows: np.ndarray, nb: int, poly: np.ndarray, prm: np.ndarray
) -> tuple[float, float, int]:
    """The QP for nominal u and previous command p, given the nb barrier rows: (x, y, status)."""
    if not (math.isfinite(ux) and math.isfinite(uy) and math.isfinite(px) and math.isfinite(py)):
        return 0.0, 0.0, BRAKING
    # the limit rows are written (and the polygon built) only for the clipping solver: the other
    # tests read the two K-gons in O(1) (``qp``'s regular forms, the rows' answers bit for bit)
    if satisfies(rows, nb, ux, uy, EPS) and _limits_keep(ux, uy, px, py, prm):
        return ux, uy, UNCHANGED
    x, y, ok = _projected(ux, uy, px, py, rows, nb, prm)
    if ok:
        return x, y, FILTERED if _barrier_active(rows, nb, x, y) else LIMITED
    n = limit_rows(rows, nb, px, py, prm)
    m = regular_polygon(poly[0], px, py, prm[S.A_MAX] * prm[S.PERIOD], prm)
    x, y, ok = solve(ux, uy, rows, n, poly, m)
    if not ok:
        x, y = least_violation(ux, uy, px, py, rows, nb, n, poly, prm)
        return x, y, BRAKING
    return x, y, FILTERED if _barrier_active(rows, nb, x, y) else LIMITED


@njit(cache=True, inline="always", error_model="numpy")
def _keeps_used(rows: np.ndarray, n: int, x: float, y: float) -> bool:
    """Whether (x, y) keeps every row the QP uses (USED) of rows[:n] within EPS."""
    for k in range(n):
        if rows[k, USED] > 0.5 and rows[k, AX] * x + rows[k, AY] * y > rows[k, BETA] + EPS:
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _projected(
    ux: float, uy: float, px: float, py: float, rows: np.ndarray, nb: int, prm: np.ndarray
) -> tuple[float, float, bool]:
    """The QP's answer when one polygon alone decides it: u projected onto the acceleration K-gon
    round the previous command (px, py), or onto the speed K-gon (circumradius ``V_MAX`` round 0).
    Each contains the QP's feasible set (the speed K-gon also where its rows are not used: then the
    acceleration K-gon lies inside it), so a projection that meets every used row (the nb barrier
    rows and the limit rows the QP uses) and lies in the acceleration K-gon is the QP's minimiser;
    the polygons are read in O(1) (``qp``'s regular forms) instead of the clipping's O(K²);
    else (0, 0, False) and :func:`qp.solve` decides."""
    r_acc = prm[S.A_MAX] * prm[S.PERIOD]
    speed = _speed_used(px, py, prm)
    if inside_regular(px, py, r_acc, prm, ux, uy):
        x, y = ux, uy
    else:
        x, y = nearest_on_regular(px, py, r_acc, prm, ux, uy)
    if _keeps_used(rows, nb, x, y) and (not speed or _speed_keeps(x, y, prm)):
        return x, y, True
    if inside_regular(0.0, 0.0, prm[S.V_MAX], prm, ux, uy):
        return 0.0, 0.0, False
    x, y = nearest_on_regular(0.0, 0.0, prm[S.V_MAX], prm, ux, uy)
    if (
        inside_regular(px, py, r_acc, prm, x, y)
        and _keeps_used(rows, nb, x, y)
        and (not speed or _speed_keeps(x, y, prm))
    ):
        return x, y, True
    return 0.0, 0.0, False


@njit(cache=True, inline="always", error_model="numpy")
def _relaxed(rows: np.ndarray, nb: int, t: float, soft_only: bool) -> None:
    """Move the first nb (barrier) rows' bounds by t: a·u ≤ β + t (``soft_only``: only the rows
    that give way first, ``barrier.SOFT``: approaching obstacles, a payload's edges)."""
    for k in range(nb):
        if not soft_only or rows[k, SOFT] > 0.5:
            rows[k, BETA] += t


@njit(cache=True, inline="always", error_model="numpy")
def _violation(rows: np.ndarray, nb: int, x: float, y: float, soft_only: bool) -> float:
    """The largest a·(x, y) − β over the used barrier rows (``soft_only``: over the ``SOFT`` ones);
    −inf without any."""
    worst = -math.inf
    for k in range(nb):
        if rows[k, USED] > 0.5 and (not soft_only or rows[k, SOFT] > 0.5):
            worst = max(worst, rows[k, AX] * x + rows[k, AY] * y - rows[k, BETA])
    return worst


@njit(cache=True, inline="always", error_model="numpy")
def _least_relaxed(
    ux: float, uy: float, px: float, py: float, rows: np.ndarray, nb: int, n: int, poly: np.ndarray,
    prm: np.ndarray, lo: float, hi: float, soft_only: bool, x: float, y: float,
) -> tuple[float, float]:
    """Bisection to ``LV_TOL`` of the least relaxation t in (lo, hi] that makes the QP feasible
    (at hi it is, with the answer (x, y)); returns the QP's answer at it. Rows are restored."""
    radius = prm[S.A_MAX] * prm[S.PERIOD]
    while hi - lo > LV_TOL:
        mid = 0.5 * (lo + hi)
        _relaxed(rows, nb, mid, soft_only)
        m = regular_polygon(poly[0], px, py, radius, prm)
        sx, sy, ok = solve(ux, uy, rows, n, poly, m)
        _relaxed(rows, nb, -mid, soft_only)
        if ok:
            hi = mid
            x, y = sx, sy
        else:
            lo = mid
    return x, y


@njit(cache=True, inline="always", error_model="numpy")
def _keeping_the_rest(
    ux: float, uy: float, px: float, py: float, rows: np.ndarray, nb: int, n: int, poly: np.ndarray,
    prm: np.ndarray,
) -> tuple[float, float, bool]:
    """The fallback's first try: every barrier kept but the ``SOFT`` ones (approaching obstacles, a
    payload's edges), which are relaxed least (uniformly); (0, 0, False) when there are none or
    the rest alone leave no command within the limits."""
    if _violation(rows, nb, 0.0, 0.0, True) == -math.inf:
        return 0.0, 0.0, False
    # the QP without the SOFT rows (USED lowered below 0.5, then restored)
    for k in range(nb):
        if rows[k, SOFT] > 0.5:
            rows[k, USED] -= 2.0
    m = regular_polygon(poly[0], px, py, prm[S.A_MAX] * prm[S.PERIOD], prm)
    x, y, ok = solve(ux, uy, rows, n, poly, m)
    for k in range(nb):
        if rows[k, SOFT] > 0.5:
            rows[k, USED] += 2.0
    if not ok:
        return 0.0, 0.0, False
    hi = _violation(rows, nb, x, y, True)
    if hi > 0.0:
        x, y = _least_relaxed(ux, uy, px, py, rows, nb, n, poly, prm, 0.0, hi, True, x, y)
    return x, y, True


@njit(cache=True, inline="always", error_model="numpy")
def _bracket(
    rows: np.ndarray, nb: int, n: int, poly: np.ndarray, px: float, py: float, radius: float, prm: np.ndarray,
    worst: float,
) -> tuple[float, float]:
    """(lo, hi) around the least uniform relaxation t* of the barrier rows, from the acceleration
    K-gon's vertices v (in the limits' polygon where they keep the speed rows): t* ≥ the largest
    over the rows of min_v a·v − β (each row on its own; the polygon's minimum of a linear function
    is at a vertex) and t* ≤ min_v max_rows a·v − β, or ``worst`` (the braking velocity's) if less.
    A narrow bracket saves the bisection's steps."""
    m = regular_polygon(poly[0], px, py, radius, prm)
    lo = 0.0
    for k in range(nb):
        if rows[k, USED] < 0.5:
            continue
        least = math.inf
        for j in range(m):
            least = min(least, rows[k, AX] * poly[0, j, 0] + rows[k, AY] * poly[0, j, 1] - rows[k, BETA])
        lo = max(lo, least)
    hi = worst
    for j in range(m):
        x = poly[0, j, 0]
        y = poly[0, j, 1]
        keeps = True
        for k in range(nb, n):  # the speed rows (the acceleration rows are not used)
            if rows[k, USED] > 0.5 and rows[k, AX] * x + rows[k, AY] * y > rows[k, BETA] + EPS:
                keeps = False
                break
        if keeps:
            hi = min(hi, _violation(rows, nb, x, y, False))
    return min(lo, hi), hi


@njit_borrowed()
def least_violation(
    ux: float, uy: float, px: float, py: float, rows: np.ndarray, nb: int, n: int, poly: np.ndarray,
    prm: np.ndarray,
) -> tuple[float, float]:
    """The fallback when no command meets every constraint: the command within the speed and
    acceleration limits that breaks the barriers least, nearest u_nom among those.

    It solves min_u max_k (a_k·u − β_k) over the limits' polygon (the least uniform relaxation t*
    of the barrier rows that makes the QP feasible, found by bisection to ``LV_TOL``), then the QP
    with every barrier relaxed by t*. A robot squeezed between two obstacles thus moves to where
    both are broken least (sideways out of the pinch) instead of braking in place; the plain
    braking velocity is kept where it breaks them less (the K-gons are inscribed: a braking step
    of exactly a·T may lie just outside them). Rows are restored before returning.

    The barriers of obstacles seen approaching and a payload's edge rows (``barrier.SOFT``) give
    way first: where the others (static obstacles, teammates) alone leave a command within the
    limits, only those are relaxed. Getting out of a moving obstacle's way is a prediction (its
    estimated velocity, the escape time); not running into a static one is within the robot's
    power. Fleeing a teammate
    taken for an obstacle (not yet identified in a scan, its speed over-estimated) once drove a
    robot into a static circle (hexagon lidar, field 1047 of ``benchmarks/safety_montecarlo.py``).
    """
    bx, by = brake(px, py, prm)
    worst = _violation(rows, nb, bx, by, False)
    if not math.isfinite(worst) or worst <= 0.0:
        return bx, by
    x, y, ok = _keeping_the_rest(ux, uy, px, py, rows, nb, n, poly, prm)
    if ok:
        return x, y
    radius = prm[S.A_MAX] * prm[S.PERIOD]
    lo, hi = _bracket(rows, nb, n, poly, px, py, radius, prm, worst)
    x = bx
    y = by
    found = False
    for _ in range(LV_STEPS):
        _relaxed(rows, nb, hi, False)
        m = regular_polygon(poly[0], px, py, radius, prm)
        sx, sy, ok = solve(ux, uy, rows, n, poly, m)
        _relaxed(rows, nb, -hi, False)
        if ok:
            x, y, found = sx, sy, True
            break
        lo = hi
        hi *= 2.0  # the brake point lies (just) outside the limits' polygon: widen
    if not found:
        return bx, by
    x, y = _least_relaxed(ux, uy, px, py, rows, nb, n, poly, prm, lo, hi, False, x, y)
    if _violation(rows, nb, x, y, False) > worst:
        return bx, by
    return x, y

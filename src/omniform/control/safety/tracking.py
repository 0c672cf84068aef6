"""The velocities of what a robot senses, estimated from its own observations over time.

A robot senses obstacle boundary points (``away`` rows p_i − q) and teammates (``robots`` rows
p_i − p_j) relative to itself. Placed by its own odometry p_i they are world points q = p_i − row.
Each step every current point is matched to the nearest point of the previous step (within
``match_distance``) and its velocity is estimated from its displacement over the control period T,
with the gain g = min(0.9, velocity_gain·T); a point without a match starts at 0.

* A teammate's centre moves with it: its velocity is low-pass filtered,
  w ← w + g·((q − q_prev)/T − w).                                                   (E1)
* An obstacle's closest point slides along the obstacle as the robot and the obstacle move past
  each other: its displacement is the obstacle's motion plus a part tangent to the obstacle,
  orthogonal to the normal n = (p_i − q)/‖p_i − q‖. Only the normal part is a measurement of the
  obstacle's velocity w: z = n·(q − q_prev)/T = n·w (for a static obstacle 0). Each point's w is
  estimated from these projections by recursive least squares with forgetting λ = 1 − g,

      K = P n / (λ + nᵀP n),   w ← w + K (z − n·w),   P ← (P − K nᵀ P) / λ,          (E2)

  started at w = 0, P = g·I (for a fixed n this is exactly the filter (E1) along n). While the
  robot drives past a translating obstacle n turns, and the estimate of w stays the obstacle's —
  so n·w, which the barrier uses, follows the turning normal without lag, where a filter on n·w
  itself trails it (2.5 cm/s in a measured chase past a disc). A direction that n has not swept
  lately keeps no information: its P grows by 1/λ per step, capped at trace P ≤ 2 (a new
  direction's first measurement then gets about half weight). Filtering the displacement vector
  instead would show a static circle as approaching (the sliding point's velocity turns).

A teammate's broadcast velocity, where the caller has it, replaces its estimate.

* (E3) A scan shows an obstacle only up to an edge (an occluder, a wall's end, returns too sparse
  at a grazing angle to join the next ones); where a cluster's nearest return is such an edge its
  "closest point" is the edge, which slides along the obstacle as the robot moves with the normal
  n oblique to the surface, so (E2) would read the slide as an approach (static walls estimated
  at up to 5–7 m/s, braking a formation apart in a corridor, docs/mujoco.md). The caller marks those rows
  (``away_static``, from ``perception.obstacles.closest_obstacles``) and they count as static: w = 0.

State row layout (one row per robot, a table (R, state_size(M, R'))): ``FIRST`` (1 until the first
step), ``N_OBS`` and ``N_ROB`` (points of the previous step), ``UX``, ``UY`` (the velocity the
previous command drives, m/s: the centre of the acceleration limit, written by
``filter.safe_command``), then M obstacle slots of ``OBS_SLOT`` floats — (q_x, q_y) world position
(m), (w_x, w_y) estimated velocity (m/s), (P_11, P_12, P_22) — and R' teammate slots of
``MATE_SLOT`` floats — (q_x, q_y) (m), (w_x, w_y) velocity (m/s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812

FIRST, N_OBS, N_ROB, UX, UY = range(5)
HEADER = 5
QX, QY, WX, WY, P11, P12, P22 = range(7)
OBS_SLOT = 7
MATE_SLOT = 4
#: the cap on trace P of (E2)
P_TRACE_MAX = 2.0


def state_size(m: int, r: int) -> int:
    """Width of a state row for M obstacle slots and R' teammate slots (the observation tables')."""
    return HEADER + OBS_SLOT * int(m) + MATE_SLOT * int(r)


def initial_state(rows: int | tuple[int, ...], m: int, r: int) -> np.ndarray:
    """A state table (..., state_size(m, r)): nothing seen yet (first-step flag set).

    Args:
        rows: the leading shape (robots, or (episodes, robots)).
        m, r: the widths of the ``away`` and ``robots`` tables the filter will be given.
    """
    if int(m) < 0 or int(r) < 0:
        raise ValueError(f"safety state: table widths must be >= 0, got m={m}, r={r}")
    shape = (rows,) if isinstance(rows, int) else tuple(rows)
    s = np.zeros((*shape, state_size(m, r)))
    s[..., FIRST] = 1.0
    return s


@njit(cache=True, inline="always", error_model="numpy")
def slot(m: int, k: int, teammate: bool) -> int:
    """Offset in a state row of obstacle slot k, or (``teammate``) of teammate slot k, for a
    table of M obstacle slots."""
    return HEADER + (OBS_SLOT * m + MATE_SLOT * k if teammate else OBS_SLOT * k)


@njit(cache=True, inline="always", error_model="numpy")
def _nearest(
    i: int, state: np.ndarray, base: int, stride: int, n_prev: int, qx: float, qy: float, match2: float
) -> int:
    """The previous point (slot index) nearest to (qx, qy) within √match2 m, −1 if none."""
    best = match2
    jb = -1
    for j in range(n_prev):
        o = base + stride * j
        e = (qx - state[i, o + QX]) ** 2 + (qy - state[i, o + QY]) ** 2
        if e <= best:
            best = e
            jb = j
    return jb


@njit(cache=True, inline="always", error_model="numpy")
def _least_squares(
    i: int, state: np.ndarray, op: int, new_state: np.ndarray, o: int, hx: float, hy: float, z: float,
    lam: float,
) -> None:
    """One step of (E2): slot op of ``state`` updated with z = n·w along n = (hx, hy) into slot o
    of ``new_state``."""
    wx = state[i, op + WX]
    wy = state[i, op + WY]
    p11 = state[i, op + P11]
    p12 = state[i, op + P12]
    p22 = state[i, op + P22]
    phx = p11 * hx + p12 * hy
    phy = p12 * hx + p22 * hy
    s = lam + hx * phx + hy * phy
    e = z - (hx * wx + hy * wy)
    new_state[i, o + WX] = wx + phx / s * e
    new_state[i, o + WY] = wy + phy / s * e
    p11 = (p11 - phx * phx / s) / lam
    p12 = (p12 - phx * phy / s) / lam
    p22 = (p22 - phy * phy / s) / lam
    shrink = min(1.0, P_TRACE_MAX / (p11 + p22))
    new_state[i, o + P11] = p11 * shrink
    new_state[i, o + P12] = p12 * shrink
    new_state[i, o + P22] = p22 * shrink


@njit(cache=True, inline="always", error_model="numpy")
def _track_obstacles(
    i: int, away: np.ndarray, n: int, static: np.ndarray, px: float, py: float, state: np.ndarray,
    new_state: np.ndarray, n_prev: int, g: float, match2: float, dt: float,
) -> None:
    """(E2) for robot i's first n obstacle points (rows p_i − q of away[i]); a row marked in
    ``static`` (R, M) starts afresh at w = 0 every step."""
    base = slot(away.shape[1], 0, False)
    for k in range(n):
        rx = away[i, k, 0]
        ry = away[i, k, 1]
        qx = px - rx
        qy = py - ry
        o = base + OBS_SLOT * k
        fresh = g <= 0.0 or static[i, k]  # a cluster edge (E3) starts afresh every step
        jb = -1 if fresh else _nearest(i, state, base, OBS_SLOT, n_prev, qx, qy, match2)
        dist = math.sqrt(rx * rx + ry * ry)
        if jb >= 0 and dist > 0.0:
            op = base + OBS_SLOT * jb
            hx = rx / dist
            hy = ry / dist
            z = (hx * (qx - state[i, op + QX]) + hy * (qy - state[i, op + QY])) / dt
            _least_squares(i, state, op, new_state, o, hx, hy, z, 1.0 - g)
        else:
            new_state[i, o + WX] = 0.0
            new_state[i, o + WY] = 0.0
            new_state[i, o + P11] = g
            new_state[i, o + P12] = 0.0
            new_state[i, o + P22] = g
        new_state[i, o + QX] = qx
        new_state[i, o + QY] = qy


@njit(cache=True, inline="always", error_model="numpy")
def _track_teammates(
    i: int, robots: np.ndarray, n: int, m: int, px: float, py: float, state: np.ndarray,
    new_state: np.ndarray, n_prev: int, g: float, match2: float, dt: float,
) -> None:
    """(E1) for robot i's first n teammates (rows p_i − p_j of robots[i]); M obstacle slots."""
    base = slot(m, 0, True)
    for k in range(n):
        qx = px - robots[i, k, 0]
        qy = py - robots[i, k, 1]
        wx = 0.0
        wy = 0.0
        jb = _nearest(i, state, base, MATE_SLOT, n_prev, qx, qy, match2) if g > 0.0 else -1
        if jb >= 0:
            op = base + MATE_SLOT * jb
            wx = state[i, op + WX]
            wy = state[i, op + WY]
            wx += g * ((qx - state[i, op + QX]) / dt - wx)
            wy += g * ((qy - state[i, op + QY]) / dt - wy)
        o = base + MATE_SLOT * k
        new_state[i, o + QX] = qx
        new_state[i, o + QY] = qy
        new_state[i, o + WX] = wx
        new_state[i, o + WY] = wy


@njit(cache=True, inline="always", error_model="numpy")
def track(
    i: int,
    odom: np.ndarray,
    away: np.ndarray,
    n_away: np.ndarray,
    robots: np.ndarray,
    n_robots: np.ndarray,
    robots_vel: np.ndarray,
    robots_vel_known: np.ndarray,
    away_static: np.ndarray,
    state: np.ndarray,
    new_state: np.ndarray,
    prm: np.ndarray,
) -> None:
    """Robot i's tracked points and their velocities (E1), (E2) into row i of ``new_state``.

    Args:
        i: the robot.
        odom: (R, 2) own positions (odometry, m).
        away: (R, M, 2) p_i − q; n_away: (R,) valid rows.
        robots: (R, R', 2) p_i − p_j; n_robots: (R,) valid rows.
        robots_vel: (R, R', 2) the teammates' broadcast velocities (m/s), aligned with ``robots``;
            robots_vel_known: (R, R') bool, where a broadcast is available (else estimated).
        away_static: (R, M) bool, obstacle rows taken as static (w = 0): a scan's cluster edges,
            whose motion along the obstacle is no measurement of its velocity (E3).
        state, new_state: (R, state_size(M, R')) state tables (read row i, write row i).
        prm: safety parameter vector.
    """
    m = away.shape[1]
    dt = prm[S.PERIOD]
    g = min(0.9, prm[S.VEL_GAIN] * dt)
    match2 = prm[S.MATCH_DIST] * prm[S.MATCH_DIST]
    first = state[i, FIRST] > 0.5
    n_obs = min(n_away[i], m)
    n_rob = min(n_robots[i], robots.shape[1])
    prev_obs = 0 if first else int(state[i, N_OBS])
    prev_rob = 0 if first else int(state[i, N_ROB])
    px = odom[i, 0]
    py = odom[i, 1]
    _track_obstacles(i, away, n_obs, away_static, px, py, state, new_state, prev_obs, g, match2, dt)
    _track_teammates(i, robots, n_rob, m, px, py, state, new_state, prev_rob, g, match2, dt)
    for k in range(n_rob):
        if robots_vel_known[i, k]:
            o = slot(m, k, True)
            new_state[i, o + WX] = robots_vel[i, k, 0]
            new_state[i, o + WY] = robots_vel[i, k, 1]
    new_state[i, FIRST] = 0.0
    new_state[i, N_OBS] = n_obs
    new_state[i, N_ROB] = n_rob

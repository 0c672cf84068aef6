"""The reactive law's one per-robot step (eqs. 3.2–3.11): every backend calls :func:`robot_step`.

One robot's controller state is a row of ``STATE_SIZE`` floats (layout below): ζ_i (the broadcast
avoidance state, eq. 3.9), γ_i and ρ_i (the PID's integral and filtered derivative, eq. 3.5), the
previous centroid error, the consensus correction q_i, the reference arc length s_i and a
first-step flag. :func:`robot_step` reads robot i's row of a state table and writes its next row
into another table, so a batch of robots that broadcast their state to each other (ζ_j, the
centroid estimates) can be stepped in any order and still see each other's state of the same
step — the fused kernel, the stepped engine and the per-robot agent all do exactly that.

Everything the step sees is local to robot i (SPEC §1): its odometry, its neighbours' relative
positions and broadcasts, the obstacle points and teammates it senses, and — only with the
thesis' central coordinator (``centroid: coordinator``) — the coordinator's centroid.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from omniform.comms import team as T  # noqa: N812
from omniform.control import params as P  # noqa: N812
from omniform.control.reactive.terms import (
    avoidance_input,
    body_gaps,
    centroid_estimate,
    clamp_norm,
    combine_command,
    zeta_rate,
)
from omniform.control.reference import advance_reference, path_point, path_shape, shaped
from omniform.control.safety.guard import guard
from omniform.core.jit import njit_borrowed

# one robot's state row
(ZETA_X, ZETA_Y, GAMMA_X, GAMMA_Y, RHO_X, RHO_Y, EPREV_X, EPREV_Y, Q_X, Q_Y, REF_S, FIRST) = range(12)
STATE_SIZE = 12


def initial_state(rows: int | tuple[int, ...]) -> np.ndarray:
    """A zeroed state table (..., STATE_SIZE) with the first-step flag set."""
    shape = (rows,) if isinstance(rows, int) else tuple(rows)
    s = np.zeros((*shape, STATE_SIZE))
    s[..., FIRST] = 1.0
    return s


@njit(cache=True, inline="always", error_model="numpy")
def restart_reference(state: np.ndarray) -> None:
    """Every robot of a state table (R, STATE_SIZE) on a new reference (``planning.takeover``): its
    arc length back to the path's start, its group PID's integral and filtered derivative to zero
    and the next step a first one (no derivative kick from the jump of the error); ζ and the
    consensus correction go on."""
    for i in range(state.shape[0]):
        state[i, REF_S] = 0.0
        for a in (GAMMA_X, GAMMA_Y, RHO_X, RHO_Y, EPREV_X, EPREV_Y):
            state[i, a] = 0.0
        state[i, FIRST] = 1.0


@njit(cache=True, inline="always", error_model="numpy")
def estimate(
    i: int,
    state: np.ndarray,
    px: float,
    py: float,
    dofs: np.ndarray,
    cx: float,
    cy: float,
    mode: int,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
) -> tuple[float, float]:
    """Robot i's centroid estimate (what it broadcasts in ``consensus`` mode), from its state row.

    Args:
        i: the robot's row of ``state`` (R, STATE_SIZE).
        px, py: own position (odometry).
        dofs: (2,) desired offset p*_cen − p*_i (transformed by the reference's formation scale
            and rotation at the robot's own progress, ``control.reference.path_shape``).
        cx, cy: the coordinator's centroid (mode 0 only).
        mode: ``params.CENTROID_SOURCES`` (0 coordinator, 1 local, 2 consensus).
        ref_path, ref_cum: the centroid reference (W, 2 or 4) and its arc lengths.
    """
    a, b = path_shape(ref_path, ref_cum, state[i, REF_S])
    dx, dy = shaped(a, b, dofs[0], dofs[1])
    return centroid_estimate(mode, px, py, dx, dy, state[i, Q_X], state[i, Q_Y], cx, cy)


@njit(cache=True, inline="always", error_model="numpy")
def advance_state(
    zx: float,
    zy: float,
    dzx: float,
    dzy: float,
    gx: float,
    gy: float,
    rx: float,
    ry: float,
    px: float,
    py: float,
    ex: float,
    ey: float,
    first: bool,
    prm: np.ndarray,
) -> tuple[float, float, float, float, float, float]:
    """ζ, γ, ρ after one step dt (explicit Euler), scalars in and out.

    ζ += ζ' dt, bounded by ``ZETA_MAX`` (eq. 3.9); γ' = −e, bounded by ``ANTI_WINDUP`` (eq. 3.5);
    ρ follows de/dt through a first-order filter of time constant ``D_TAU``; (px, py) is the previous
    step's centroid error (ignored on the ``first`` step), (ex, ey) this step's.
    """
    dt = prm[P.DT]
    if prm[P.T_DIFFUSION] > 0.5:
        zx, zy = clamp_norm(zx + dzx * dt, zy + dzy * dt, prm[P.ZETA_MAX])
    gx, gy = clamp_norm(gx - ex * dt, gy - ey * dt, prm[P.ANTI_WINDUP])
    if first:
        px = ex
        py = ey
    gain = dt / max(prm[P.D_TAU], dt)
    rx += gain * ((ex - px) / dt - rx)
    ry += gain * ((ey - py) / dt - ry)
    return zx, zy, gx, gy, rx, ry


@njit(cache=True, inline="always", error_model="numpy")
def _none_seen(i: int, valid: np.ndarray, nbr_cnt: np.ndarray) -> bool:
    """Whether robot i has graph neighbours and sees none of them (scan sensing: none identified)."""
    if nbr_cnt[i] == 0:
        return False
    for k in range(nbr_cnt[i]):  # noqa: SIM110 (a loop compiles; a generator in all() does not)
        if valid[i, k]:
            return False
    return True


@njit_borrowed(inline="always")
def robot_step(
    i: int, odom: np.ndarray, rel: np.ndarray, valid: np.ndarray, away: np.ndarray, n_away: np.ndarray,
    robots: np.ndarray, n_robots: np.ndarray, znb: np.ndarray, est_nbr: np.ndarray, cx: float, cy: float,
    nbr_w: np.ndarray, nbr_cnt: np.ndarray, desired_rel: np.ndarray, dofs: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, c_f: np.ndarray, state: np.ndarray, new_state: np.ndarray, wbuf: np.ndarray,
    scratch: np.ndarray, prm: np.ndarray, safety: tuple[Any, ...],
) -> tuple[float, float]:
    """Robot i's command u_i (eq. 3.2) from its local observation, through the safety filter, and
    its next state row.

    Every array is a table over the robots of one episode; the step reads robot i's rows only
    (its own observation and parameters) and writes robot i's row of ``new_state`` (and of the
    safety filter's tables). The law's own state follows its nominal command (eq. 3.2); the
    returned command is the filter's (``control.safety.guard``; the nominal one with the filter
    off).

    Args:
        i: the robot.
        odom: (R, 2) own positions (odometry, m).
        rel: (R, K, 2) measured p_j − p_i of the neighbour slots; valid: (R, K) bool, seen or not
            (an unseen neighbour gets formation weight 0).
        away: (R, M, 2) p_i − q for the obstacle boundary points q the robot senses; n_away: (R,)
            valid rows.
        robots: (R, R', 2) p_i − p_j for the other robots it senses (centres); n_robots: (R,).
        znb: (K, 2) robot i's neighbours' broadcast ζ_j; est_nbr: (K, 2) their broadcast centroid
            estimates (read in ``consensus`` mode only).
        cx, cy: the coordinator's centroid (``coordinator`` mode only).
        nbr_w: (R, K) edge weights w_ij; nbr_cnt: (R,) neighbour slots in use.
        desired_rel: (R, K, 2) desired p*_j − p*_i; dofs: (R, 2) desired offsets p*_cen − p*_i.
        ref_path, ref_cum: (W, 2) the centroid reference and its arc lengths; (W, 4) when the
            formation squeezes (scale and rotation per vertex, ``control.reference.path_shape``).
        c_f: (R,) effective formation gains (``control.gains``).
        state, new_state: (R, STATE_SIZE) state tables (read row i, write row i).
        wbuf: (K,) work space; scratch: (max(M, R', 1), 2) work space.
        prm: parameter vector (``control.params``).
        safety: robot i's episode's safety filter tables (``control.safety.guard``).

    Returns:
        (u_x, u_y) in m/s, world axes.
    """
    mode = int(prm[P.CENTROID])
    # the formation as the reference shapes it here: A = σ R(θ) (identity unless it squeezes)
    a, b = path_shape(ref_path, ref_cum, state[i, REF_S])
    dx, dy = shaped(a, b, dofs[i, 0], dofs[i, 1])
    est_x, est_y = centroid_estimate(
        mode, odom[i, 0], odom[i, 1], dx, dy, state[i, Q_X], state[i, Q_Y], cx, cy
    )
    rx, ry = path_point(ref_path, ref_cum, state[i, REF_S])
    ex = est_x - rx
    ey = est_y - ry
    ux, uy, dzx, dzy = _command(
        i, rel, valid, away, n_away, robots, n_robots, znb, nbr_w, nbr_cnt, desired_rel, a, b, c_f, state,
        ex, ey, wbuf, scratch, prm,
    )
    if prm[P.IDENT_GAIN] > 0.0 and _none_seen(i, valid, nbr_cnt):
        # identification manoeuvre: along the robot's own formation ray, so its motion differs
        ux -= prm[P.IDENT_GAIN] * dofs[i, 0]
        uy -= prm[P.IDENT_GAIN] * dofs[i, 1]
    next_state(i, state, new_state, dzx, dzy, ex, ey, est_x, est_y, est_nbr, nbr_w, nbr_cnt, ref_cum, prm)
    form = (rel, valid, desired_rel, nbr_cnt, a, b)  # the payload's edge bound (B5) reads them
    return guard(i, ux, uy, odom, away, n_away, robots, n_robots, safety, form)


@njit(cache=True, inline="always", error_model="numpy")
def team_step(
    odom: np.ndarray, rel: np.ndarray, valid: np.ndarray, away: np.ndarray, n_away: np.ndarray,
    robots: np.ndarray, n_robots: np.ndarray, cx: float, cy: float, nbr: np.ndarray, nbr_w: np.ndarray,
    nbr_cnt: np.ndarray, desired_rel: np.ndarray, dofs: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, c_f: np.ndarray, prm: np.ndarray, state: np.ndarray, new_state: np.ndarray,
    est: np.ndarray, u: np.ndarray, safety: tuple[Any, ...], znb: np.ndarray, enb: np.ndarray,
    wbuf: np.ndarray, scratch: np.ndarray,
) -> None:
    """:func:`robot_step` for every robot of one episode when every message arrives as sent (no
    ``comms``): each robot reads its graph neighbours' ζ and centroid estimates ``est`` (N, 2) as
    they are now. Tables as :func:`robot_step`'s; u (N, 2) written; znb, enb (K, 2), wbuf, scratch
    work space. The fused kernel and the stepped engine's batch part both call it."""
    for i in range(odom.shape[0]):
        for k in range(nbr_cnt[i]):
            j = nbr[i, k]
            znb[k, 0] = state[j, ZETA_X]
            znb[k, 1] = state[j, ZETA_Y]
            enb[k, 0] = est[j, 0]
            enb[k, 1] = est[j, 1]
        u[i, 0], u[i, 1] = robot_step(
            i, odom, rel, valid, away, n_away, robots, n_robots, znb, enb, cx, cy, nbr_w, nbr_cnt,
            desired_rel, dofs, ref_path, ref_cum, c_f, state, new_state, wbuf, scratch, prm, safety,
        )


@njit(cache=True, inline="always", error_model="numpy")
def linked_team_step(
    step: int, comms: tuple[Any, ...], odom: np.ndarray, rel: np.ndarray, sees: np.ndarray, valid: np.ndarray,
    away: np.ndarray, n_away: np.ndarray, robots: np.ndarray, n_robots: np.ndarray, cx: float, cy: float,
    nbr: np.ndarray, nbr_cnt: np.ndarray, desired_rel: np.ndarray, dofs: np.ndarray, ref_path: np.ndarray,
    ref_cum: np.ndarray, c_f: np.ndarray, prm: np.ndarray, state: np.ndarray, new_state: np.ndarray,
    est: np.ndarray, u: np.ndarray, safety: tuple[Any, ...], znb: np.ndarray, enb: np.ndarray,
    wbuf: np.ndarray, scratch: np.ndarray,
) -> None:
    """:func:`team_step` with ``comms`` on: every robot broadcasts (ζ, its estimate), the links
    deliver (``comms.team.exchange``), and each robot steps on what it holds of each link — a link
    that does not count is an unseen neighbour whose estimate is its own (no consensus pull). A
    dead robot, and every robot while the team holds, commands zero with its state frozen.

    ``comms``: (cprm, fail_step, edge_tag, seed, msgs (N, 6), chan, team, tvel, tnbr) of one
    episode (``comms.team``; tvel, tnbr: ``comms.team.velocity_tables``); ``sees`` (N, K) the
    neighbours the sensing sees, ``valid`` (N, K) work space written with sees ∧ link fresh (what
    the law is given). A robot broadcasts its measured velocity too: the safety filter's edge rows
    (a payload's bound) use the one held of each neighbour, NaN (not known) on a link that does not
    count. Other tables as :func:`team_step`'s. The fused kernel and the stepped engine's batch part
    both call it."""
    cprm, fail_step, edge_tag, seed, msgs, chan, team, tvel, tnbr = comms
    n = odom.shape[0]
    vel = safety[0]
    for j in range(n):
        msgs[j, 0] = state[j, ZETA_X]
        msgs[j, 1] = state[j, ZETA_Y]
        msgs[j, 2] = est[j, 0]
        msgs[j, 3] = est[j, 1]
        msgs[j, 4] = vel[j, 0]
        msgs[j, 5] = vel[j, 1]
        tvel[j, 0] = vel[j, 0]
        tvel[j, 1] = vel[j, 1]
    holding = T.exchange(step, msgs, nbr, nbr_cnt, edge_tag, fail_step, chan, team, cprm, seed)
    held = chan[3]
    w = team[0]
    told = (tvel, safety[1], safety[2], safety[3], safety[4], safety[5], safety[6], safety[7], safety[8],
            safety[9], tnbr)  # fmt: skip
    if int(prm[P.CENTROID]) == 0:
        cx, cy = T.coordinator_centroid(odom, dofs, team[1], cx, cy)
    for i in range(n):
        if T.halted(step, i, fail_step, holding):
            u[i, 0] = 0.0
            u[i, 1] = 0.0
            T.hold_rows(i, state, new_state, safety[3], safety[4])
            continue
        for k in range(nbr_cnt[i]):
            ok = T.link_view(step, i, k, chan, w, cprm)
            valid[i, k] = sees[i, k] and ok
            znb[k, 0] = held[i, k, 0]
            znb[k, 1] = held[i, k, 1]
            enb[k, 0] = held[i, k, 2] if ok else est[i, 0]
            enb[k, 1] = held[i, k, 3] if ok else est[i, 1]
            r = tnbr[i, k]
            tvel[r, 0] = held[i, k, 4] if ok else math.nan
            tvel[r, 1] = held[i, k, 5] if ok else math.nan
        u[i, 0], u[i, 1] = robot_step(
            i, odom, rel, valid, away, n_away, robots, n_robots, znb, enb, cx, cy, w, nbr_cnt, desired_rel,
            dofs, ref_path, ref_cum, c_f, state, new_state, wbuf, scratch, prm, told,
        )


@njit(cache=True, inline="always", error_model="numpy")
def _command(
    i: int,
    rel: np.ndarray,
    valid: np.ndarray,
    away: np.ndarray,
    n_away: np.ndarray,
    robots: np.ndarray,
    n_robots: np.ndarray,
    znb: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    desired_rel: np.ndarray,
    a: float,
    b: float,
    c_f: np.ndarray,
    state: np.ndarray,
    ex: float,
    ey: float,
    wbuf: np.ndarray,
    scratch: np.ndarray,
    prm: np.ndarray,
) -> tuple[float, float, float, float]:
    """Robot i's command u_i = u^f + u^g + u^o (eq. 3.2) and its ζ_i' (eq. 3.9), for the centroid
    error (ex, ey), with the desired offsets transformed by A = [[a, −b], [b, a]] (the reference's
    scale and rotation); other arguments as :func:`robot_step`. Leaves the formation weights (0 for
    an unseen neighbour) in ``wbuf``."""
    cnt = nbr_cnt[i]
    ufx = 0.0
    ufy = 0.0
    for k in range(cnt):
        wk = nbr_w[i, k] if valid[i, k] else 0.0
        wbuf[k] = wk
        dx, dy = shaped(a, b, desired_rel[i, k, 0], desired_rel[i, k, 1])
        ufx += wk * (rel[i, k, 0] - dx)
        ufy += wk * (rel[i, k, 1] - dy)
    ufx *= c_f[i]
    ufy *= c_f[i]
    radius = prm[P.RADIUS]
    m = body_gaps(away[i], n_away[i], radius, prm[P.R_SAFE], scratch)
    uax, uay = avoidance_input(
        scratch, m, prm[P.R_SAFE], prm[P.C_ALPHA], prm[P.ALPHA_CONTINUOUS] > 0.5, prm[P.TANGENTIAL], -ex, -ey
    )
    urx = 0.0
    ury = 0.0
    if prm[P.ROBOT_SAFE] > 0.0:
        mr = body_gaps(robots[i], n_robots[i], 2.0 * radius, prm[P.ROBOT_SAFE], scratch)
        urx, ury = avoidance_input(scratch, mr, prm[P.ROBOT_SAFE], prm[P.C_ALPHA], True, 0.0, 0.0, 0.0)
    zx = state[i, ZETA_X]
    zy = state[i, ZETA_Y]
    dzx = 0.0
    dzy = 0.0
    if prm[P.T_DIFFUSION] > 0.5:
        dzx, dzy = zeta_rate(zx, zy, znb, wbuf, cnt, prm[P.C_ZETA], uax, uay, prm[P.ZETA_LEAK])
    ux, uy = combine_command(
        ufx, ufy, uax, uay, urx, ury, zx, zy, ex, ey, state[i, GAMMA_X], state[i, GAMMA_Y],
        state[i, RHO_X], state[i, RHO_Y], prm,
    )
    return ux, uy, dzx, dzy


@njit(cache=True, inline="always", error_model="numpy")
def next_state(
    i: int,
    state: np.ndarray,
    new_state: np.ndarray,
    dzx: float,
    dzy: float,
    ex: float,
    ey: float,
    est_x: float,
    est_y: float,
    est_nbr: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    ref_cum: np.ndarray,
    prm: np.ndarray,
) -> None:
    """Robot i's state row after the step: ζ, γ, ρ (:func:`advance_state`), the error the command
    used, the reference progress, and the consensus correction q_i' = −k Σ_j w_ij (x_i − x_j) with
    the neighbours' broadcast estimates x_j (keeps mean(x) = mean(p); ``centroid: consensus``)."""
    zx, zy, gx, gy, rhx, rhy = advance_state(
        state[i, ZETA_X], state[i, ZETA_Y], dzx, dzy, state[i, GAMMA_X], state[i, GAMMA_Y], state[i, RHO_X],
        state[i, RHO_Y], state[i, EPREV_X], state[i, EPREV_Y], ex, ey, state[i, FIRST] > 0.5, prm,
    )
    new_state[i, ZETA_X] = zx
    new_state[i, ZETA_Y] = zy
    new_state[i, GAMMA_X] = gx
    new_state[i, GAMMA_Y] = gy
    new_state[i, RHO_X] = rhx
    new_state[i, RHO_Y] = rhy
    new_state[i, EPREV_X] = ex
    new_state[i, EPREV_Y] = ey
    new_state[i, REF_S] = advance_reference(state[i, REF_S], ex, ey, ref_cum[ref_cum.shape[0] - 1], prm)
    new_state[i, FIRST] = 0.0
    qx = state[i, Q_X]
    qy = state[i, Q_Y]
    if int(prm[P.CENTROID]) == 2:
        gxs = 0.0
        gys = 0.0
        for k in range(nbr_cnt[i]):
            gxs += nbr_w[i, k] * (est_x - est_nbr[k, 0])
            gys += nbr_w[i, k] * (est_y - est_nbr[k, 1])
        qx -= prm[P.K_CONSENSUS] * gxs * prm[P.DT]
        qy -= prm[P.K_CONSENSUS] * gys * prm[P.DT]
    new_state[i, Q_X] = qx
    new_state[i, Q_Y] = qy

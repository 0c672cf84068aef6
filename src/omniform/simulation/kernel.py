"""The fused batch kernel: every episode of a batch stepped with ideal sensing in compiled code.

Episodes are independent, so the kernel runs them in parallel (``prange``) and each one steps
until it finishes (done masks are per episode: a finished episode costs nothing more). Within an
episode every step does, in order: observe (closest obstacle points, neighbour relative positions)
→ check collisions and score metrics → control each robot from its local observation with the
functions of :mod:`omniform.control.reactive` → actuator model → integrate (explicit Euler).

Outcome codes in ``metrics[:, M_STATUS]``: see ``STATUS_NAMES``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import (
    avoidance_input,
    clamp_norm,
    formation_term,
    group_scale,
    group_term,
    zeta_rate,
)
from omniform.models.actuator import actuate
from omniform.simulation.cache import invalidate_stale_kernel_cache
from omniform.world.geometry import KIND_SEGMENT, closest_on_obstacle, segments_cross

invalidate_stale_kernel_cache()

ST_RUNNING, ST_SUCCESS, ST_COLLISION, ST_TIMEOUT, ST_STALLED, ST_FORMATION = range(6)
STATUS_NAMES = (None, None, "collision", "timeout", "stalled", "formation")

(
    M_STATUS,
    M_TIME_TO_GOAL,
    M_MIN_CLEARANCE,
    M_MIN_SEPARATION,
    M_EF_SUMSQ,
    M_SAMPLES,
    M_EF_MAX,
    M_EF_FINAL,
    M_END_TIME,
    M_EVENT_X,
    M_EVENT_Y,
    N_METRICS,
) = range(12)

LOG_FIELDS = 6  # px, py, vx, vy, ux, uy per robot; zeta logged separately


@njit(cache=True, inline="always", error_model="numpy")
def path_point(path: np.ndarray, cum: np.ndarray, s: float) -> tuple[float, float]:
    """Point at arc length s along the reference polyline ``path`` (W, 2) with cumulative lengths ``cum``."""
    w = path.shape[0]
    if w == 1 or s <= 0.0:
        return path[0, 0], path[0, 1]
    if s >= cum[w - 1]:
        return path[w - 1, 0], path[w - 1, 1]
    k = 0
    while k < w - 2 and cum[k + 1] < s:
        k += 1
    seg = cum[k + 1] - cum[k]
    f = (s - cum[k]) / seg if seg > 0.0 else 0.0
    return path[k, 0] + f * (path[k + 1, 0] - path[k, 0]), path[k, 1] + f * (path[k + 1, 1] - path[k, 1])


@njit(cache=True, error_model="numpy")
def simulate_episode(
    p0: np.ndarray,
    desired: np.ndarray,
    desired_rel: np.ndarray,
    nbr: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    offsets: np.ndarray,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    prm: np.ndarray,
    n_steps: int,
    log_every: int,
    metrics: np.ndarray,
    path_len: np.ndarray,
    dist_err: np.ndarray,
    log: np.ndarray,
    log_zeta: np.ndarray,
    log_ref: np.ndarray,
    logging: bool,
) -> None:
    """Run one episode to its end, writing metrics and (optionally) a log.

    Args:
        p0: (N, 2) start positions.
        desired: (N, 2) desired positions p*_i.
        desired_rel: (N, Kmax, 2) p*_j − p*_i for each neighbour slot.
        nbr, nbr_w, nbr_cnt: neighbour table (see ``formation.graph.neighbour_table``).
        kinds, circles, segs, seg_range: the world (see ``world.world.World``).
        offsets: (n_steps + 1, K, 2) obstacle displacement at each step.
        ref_path, ref_cum: (W, 2) centroid reference path and its cumulative arc lengths.
        prm: parameter vector (``control.params``).
        metrics: (N_METRICS,) output; path_len: (N,) output; dist_err: (N, 2) output sums of the
            |‖p_j − p_0‖ − ‖p*_j − p*_0‖| error and its square (row 0 unused).
        log: (T, N, 6), log_zeta: (T, N, 2), log_ref: (T, 2) outputs when ``logging``.
    """
    n = p0.shape[0]
    kmax = nbr.shape[1]
    n_obs = kinds.shape[0]
    dt = prm[P.DT]
    radius = prm[P.RADIUS]
    r_safe = prm[P.R_SAFE]
    r_robot = prm[P.ROBOT_SAFE]
    group_priority = prm[P.GROUP_PRIORITY] > 0.5 and prm[P.ACT_ENABLED] > 0.5
    centroid_mode = int(prm[P.CENTROID])
    leak = prm[P.ZETA_LEAK]
    zmax = prm[P.ZETA_MAX]
    windup = prm[P.ANTI_WINDUP]
    tau = prm[P.D_TAU]
    k_cons = prm[P.K_CONSENSUS]
    diffusion = prm[P.T_DIFFUSION] > 0.5
    act_on = prm[P.ACT_ENABLED] > 0.5
    path_total = ref_cum[ref_cum.shape[0] - 1]
    goal_x = ref_path[ref_path.shape[0] - 1, 0]
    goal_y = ref_path[ref_path.shape[0] - 1, 1]

    p = p0.copy()
    p_old = p0.copy()
    v = np.zeros((n, 2))
    u = np.zeros((n, 2))
    zeta = np.zeros((n, 2))
    dzeta = np.zeros((n, 2))
    gamma = np.zeros((n, 2))
    rho = np.zeros((n, 2))
    e = np.zeros((n, 2))
    e_prev = np.zeros((n, 2))
    q = np.zeros((n, 2))
    est = np.zeros((n, 2))
    ref_s = np.zeros(n)
    rel = np.zeros((kmax, 2))
    znb = np.zeros((kmax, 2))
    away = np.zeros((max(n_obs, n, 1), 2))
    cp = np.zeros((n, max(n_obs, 1), 3))
    pair = np.zeros((n, n))
    dstar0 = np.zeros(n)
    for j in range(1, n):
        dstar0[j] = math.sqrt((desired[j, 0] - desired[0, 0]) ** 2 + (desired[j, 1] - desired[0, 1]) ** 2)
    dcen_x = 0.0
    dcen_y = 0.0
    for i in range(n):
        dcen_x += desired[i, 0] / n
        dcen_y += desired[i, 1] / n

    min_clear = np.inf
    min_sep = np.inf
    ef_sumsq = 0.0
    ef_max = 0.0
    ef = 0.0
    samples = 0
    since = -1.0
    best = np.inf
    best_t = 0.0
    status = ST_RUNNING
    t_goal = np.nan
    t = 0.0
    ev_x = np.nan
    ev_y = np.nan
    n_edges = 0
    for i in range(n):
        for k in range(nbr_cnt[i]):
            if nbr[i, k] > i:
                n_edges += 1

    for step in range(n_steps + 1):
        t = step * dt
        cx = 0.0
        cy = 0.0
        for i in range(n):
            cx += p[i, 0] / n
            cy += p[i, 1] / n
        # --- collisions and clearance (body disc of `radius`)
        collided = False
        for i in range(n):
            for k in range(n_obs):
                qx, qy, d = closest_on_obstacle(
                    p[i, 0],
                    p[i, 1],
                    kinds[k],
                    circles[k],
                    segs,
                    seg_range[k, 0],
                    seg_range[k, 1],
                    offsets[step, k, 0],
                    offsets[step, k, 1],
                )
                cp[i, k, 0] = qx
                cp[i, k, 1] = qy
                cp[i, k, 2] = d
                clear = d - radius
                if clear < min_clear:
                    min_clear = clear
                if clear < 0.0:
                    collided = True
                if step > 0 and kinds[k] == KIND_SEGMENT:
                    s0 = seg_range[k, 0]
                    ox = offsets[step, k, 0]
                    oy = offsets[step, k, 1]
                    if segments_cross(
                        p_old[i, 0],
                        p_old[i, 1],
                        p[i, 0],
                        p[i, 1],
                        segs[s0, 0] + ox,
                        segs[s0, 1] + oy,
                        segs[s0, 2] + ox,
                        segs[s0, 3] + oy,
                    ):
                        collided = True
                        min_clear = min(min_clear, -radius)
            for j in range(i + 1, n):
                sep = math.sqrt((p[i, 0] - p[j, 0]) ** 2 + (p[i, 1] - p[j, 1]) ** 2)
                pair[i, j] = sep
                pair[j, i] = sep
                if sep < min_sep:
                    min_sep = sep
                if radius > 0.0 and sep < 2.0 * radius:
                    collided = True
        # --- formation error (SPEC §5) and distance error to robot 0 (Table 5.3)
        acc = 0.0
        for i in range(n):
            for k in range(nbr_cnt[i]):
                j = nbr[i, k]
                if j > i:
                    ex_ = p[j, 0] - p[i, 0] - desired_rel[i, k, 0]
                    ey_ = p[j, 1] - p[i, 1] - desired_rel[i, k, 1]
                    acc += ex_ * ex_ + ey_ * ey_
        ef = math.sqrt(acc / max(n_edges, 1))
        ef_sumsq += ef * ef
        ef_max = max(ef_max, ef)
        samples += 1
        for j in range(1, n):
            err = abs(pair[0, j] - dstar0[j])
            dist_err[j, 0] += err
            dist_err[j, 1] += err * err
        if collided:
            status = ST_COLLISION
            ev_x = cx
            ev_y = cy
            break
        # --- success, stall (progress = remaining reference path + distance to the reference)
        ref_min = ref_s[0]
        for i in range(1, n):
            ref_min = min(ref_min, ref_s[i])
        rx0, ry0 = path_point(ref_path, ref_cum, ref_min)
        to_goal = math.sqrt((cx - goal_x) ** 2 + (cy - goal_y) ** 2)
        in_goal = to_goal <= prm[P.GOAL_TOL] and ref_min >= path_total - 1e-9
        if in_goal:
            if since < 0.0:
                since = t
            if t - since >= prm[P.SETTLE] - 1e-12 and ef <= prm[P.FORM_TOL]:
                status = ST_SUCCESS
                t_goal = since
                break
        else:
            since = -1.0
        progress = (path_total - ref_min) + math.sqrt((cx - rx0) ** 2 + (cy - ry0) ** 2)
        if progress < best - prm[P.STALL_PROGRESS]:
            best = progress
            best_t = t
        elif not in_goal and t - best_t > prm[P.STALL_TIME]:
            status = ST_STALLED
            ev_x = cx
            ev_y = cy
            break
        if step == n_steps:
            break
        # --- centroid estimates: coordinator (true centroid), local (own position + desired offset),
        # consensus (x_i = p_i + q_i, q' = −k Σ w (x_i − x_j): mean(x) = mean(p) at all times)
        for i in range(n):
            if centroid_mode == 0:
                est[i, 0] = cx
                est[i, 1] = cy
            elif centroid_mode == 1:
                est[i, 0] = p[i, 0] - desired[i, 0] + dcen_x
                est[i, 1] = p[i, 1] - desired[i, 1] + dcen_y
            else:
                est[i, 0] = p[i, 0] + q[i, 0]
                est[i, 1] = p[i, 1] + q[i, 1]
        # --- control, robot by robot, from local information
        for i in range(n):
            cnt = nbr_cnt[i]
            for k in range(cnt):
                j = nbr[i, k]
                rel[k, 0] = p[j, 0] - p[i, 0]
                rel[k, 1] = p[j, 1] - p[i, 1]
                znb[k, 0] = zeta[j, 0]
                znb[k, 1] = zeta[j, 1]
            rx, ry = path_point(ref_path, ref_cum, ref_s[i])
            e[i, 0] = est[i, 0] - rx
            e[i, 1] = est[i, 1] - ry
            ufx, ufy = formation_term(rel, desired_rel[i], nbr_w[i], cnt, prm[P.C_F])
            m = 0
            for k in range(n_obs):
                qx = cp[i, k, 0]
                qy = cp[i, k, 1]
                d = cp[i, k, 2]
                if d - radius <= r_safe:
                    # clearance is measured from the body; the law sees the boundary point as if the
                    # robot were a point `radius` closer
                    ax_ = p[i, 0] - qx
                    ay_ = p[i, 1] - qy
                    nrm = math.sqrt(ax_ * ax_ + ay_ * ay_)
                    if nrm > 1e-12:
                        sc = max(nrm - radius, 1e-6) / nrm
                        away[m, 0] = ax_ * sc
                        away[m, 1] = ay_ * sc
                        m += 1
            uax, uay = avoidance_input(
                away,
                m,
                r_safe,
                prm[P.C_ALPHA],
                prm[P.ALPHA_CONTINUOUS] > 0.5,
                prm[P.TANGENTIAL],
                -e[i, 0],
                -e[i, 1],
            )
            urx = 0.0
            ury = 0.0
            if r_robot > 0.0:
                # other robots' bodies as seen by robot i's own sensing, pushed back directly
                mr = 0
                for j in range(n):
                    if j != i:
                        nrm = pair[i, j]
                        gap = nrm - 2.0 * radius
                        if nrm > 1e-12 and gap <= r_robot:
                            sc = max(gap, 1e-6) / nrm
                            away[mr, 0] = (p[i, 0] - p[j, 0]) * sc
                            away[mr, 1] = (p[i, 1] - p[j, 1]) * sc
                            mr += 1
                urx, ury = avoidance_input(away, mr, r_robot, prm[P.C_ALPHA], True, 0.0, 0.0, 0.0)
            if diffusion:
                dzeta[i, 0], dzeta[i, 1] = zeta_rate(
                    zeta[i, 0], zeta[i, 1], znb, nbr_w[i], cnt, prm[P.C_ZETA], uax, uay, leak
                )
                uox = zeta[i, 0] + prm[P.DIRECT] * uax
                uoy = zeta[i, 1] + prm[P.DIRECT] * uay
            else:
                uox = uax
                uoy = uay
            ugx, ugy = group_term(
                e[i, 0],
                e[i, 1],
                gamma[i, 0],
                gamma[i, 1],
                rho[i, 0],
                rho[i, 1],
                prm[P.C_P],
                prm[P.C_I],
                prm[P.C_D],
            )
            gs = 1.0
            if group_priority:
                gs = group_scale(
                    prm[P.T_FORMATION] * ufx + prm[P.T_AVOID] * (uox + urx),
                    prm[P.T_FORMATION] * ufy + prm[P.T_AVOID] * (uoy + ury),
                    prm[P.T_GROUP] * ugx,
                    prm[P.T_GROUP] * ugy,
                    prm[P.MAX_SPEED],
                )
            u[i, 0] = prm[P.T_FORMATION] * ufx + gs * prm[P.T_GROUP] * ugx + prm[P.T_AVOID] * (uox + urx)
            u[i, 1] = prm[P.T_FORMATION] * ufy + gs * prm[P.T_GROUP] * ugy + prm[P.T_AVOID] * (uoy + ury)
        # --- log the state this control acted on
        if logging and step % log_every == 0:
            row = step // log_every
            for i in range(n):
                log[row, i, 0] = p[i, 0]
                log[row, i, 1] = p[i, 1]
                log[row, i, 4] = u[i, 0]
                log[row, i, 5] = u[i, 1]
                log_zeta[row, i, 0] = zeta[i, 0]
                log_zeta[row, i, 1] = zeta[i, 1]
            log_ref[row, 0], log_ref[row, 1] = path_point(ref_path, ref_cum, ref_min)
        # --- actuator and integration
        for i in range(n):
            v[i, 0], v[i, 1] = actuate(
                u[i, 0],
                u[i, 1],
                v[i, 0],
                v[i, 1],
                dt,
                act_on,
                prm[P.DEADZONE],
                prm[P.MIN_SPEED],
                prm[P.MAX_SPEED],
                prm[P.MAX_ACCEL],
                prm[P.S_WIDTH],
            )
            if logging and step % log_every == 0:
                log[step // log_every, i, 2] = v[i, 0]
                log[step // log_every, i, 3] = v[i, 1]
        for i in range(n):
            p_old[i, 0] = p[i, 0]
            p_old[i, 1] = p[i, 1]
            p[i, 0] += v[i, 0] * dt
            p[i, 1] += v[i, 1] * dt
            path_len[i] += math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2) * dt
            if diffusion:
                zeta[i, 0], zeta[i, 1] = clamp_norm(
                    zeta[i, 0] + dzeta[i, 0] * dt, zeta[i, 1] + dzeta[i, 1] * dt, zmax
                )
            gamma[i, 0], gamma[i, 1] = clamp_norm(
                gamma[i, 0] - e[i, 0] * dt, gamma[i, 1] - e[i, 1] * dt, windup
            )
            if step == 0:
                e_prev[i, 0] = e[i, 0]
                e_prev[i, 1] = e[i, 1]
            rho[i, 0] += dt / max(tau, dt) * ((e[i, 0] - e_prev[i, 0]) / dt - rho[i, 0])
            rho[i, 1] += dt / max(tau, dt) * ((e[i, 1] - e_prev[i, 1]) / dt - rho[i, 1])
            e_prev[i, 0] = e[i, 0]
            e_prev[i, 1] = e[i, 1]
            rx, ry = path_point(ref_path, ref_cum, ref_s[i])
            if (
                ref_s[i] < path_total
                and (est[i, 0] - rx) ** 2 + (est[i, 1] - ry) ** 2 < prm[P.LOOKAHEAD] ** 2
            ):
                ref_s[i] = min(path_total, ref_s[i] + prm[P.REF_SPEED] * dt)
        if centroid_mode == 2:
            for i in range(n):
                gx = 0.0
                gy = 0.0
                for k in range(nbr_cnt[i]):
                    j = nbr[i, k]
                    gx += nbr_w[i, k] * (est[i, 0] - est[j, 0])
                    gy += nbr_w[i, k] * (est[i, 1] - est[j, 1])
                dzeta[i, 0] = gx
                dzeta[i, 1] = gy
            for i in range(n):
                q[i, 0] -= k_cons * dzeta[i, 0] * dt
                q[i, 1] -= k_cons * dzeta[i, 1] * dt

    if status == ST_RUNNING:
        status = ST_TIMEOUT
        if since >= 0.0 and t - since >= prm[P.SETTLE] - 1e-12:
            status = ST_FORMATION
        ev_x = cx
        ev_y = cy
    metrics[M_STATUS] = status
    metrics[M_TIME_TO_GOAL] = t_goal
    metrics[M_MIN_CLEARANCE] = min_clear
    metrics[M_MIN_SEPARATION] = min_sep
    metrics[M_EF_SUMSQ] = ef_sumsq
    metrics[M_SAMPLES] = samples
    metrics[M_EF_MAX] = ef_max
    metrics[M_EF_FINAL] = ef
    metrics[M_END_TIME] = t
    metrics[M_EVENT_X] = ev_x
    metrics[M_EVENT_Y] = ev_y


@njit(cache=True, parallel=True, error_model="numpy")
def simulate_batch(
    p0: np.ndarray,
    desired: np.ndarray,
    desired_rel: np.ndarray,
    nbr: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    offsets: np.ndarray,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    prm: np.ndarray,
    n_steps: int,
    log_every: int,
    log_slot: np.ndarray,
    metrics: np.ndarray,
    path_len: np.ndarray,
    dist_err: np.ndarray,
    log: np.ndarray,
    log_zeta: np.ndarray,
    log_ref: np.ndarray,
) -> None:
    """All episodes of a batch; p0 is (B, N, 2), outputs are (B, ...) and logs (L, T, ...).

    ``log_slot[b]`` is the log row of episode b, or −1 for an unlogged episode.
    """
    for b in prange(p0.shape[0]):
        slot = log_slot[b]
        s = max(slot, 0)
        simulate_episode(
            p0[b],
            desired,
            desired_rel,
            nbr,
            nbr_w,
            nbr_cnt,
            kinds,
            circles,
            segs,
            seg_range,
            offsets,
            ref_path,
            ref_cum,
            prm,
            n_steps,
            log_every,
            metrics[b],
            path_len[b],
            dist_err[b],
            log[s],
            log_zeta[s],
            log_ref[s],
            slot >= 0,
        )

"""The Dynamic Window Approach for the formation centroid (thesis §2.1.1, §3.2, eq. 3.12–3.13).

One robot's decision, in numba, from its own local costmap: the distance field of the obstacle
points it senses (``control.dwa_costmap``), its estimate of the formation centroid, its previous
DWA command and the reference path (the planner's path, or the straight line to the goal).

1. **Dynamic window** (§3.2.1). Samples (v_x, v_y, ω) form an n_vx × n_vy × n_ω lattice; v is in
   the frame of a virtual centroid heading θ (which ω turns, so rollouts curve). Translational
   samples lie in the disc of radius a_max·T around the current velocity (T = decision period)
   and in the speed disc ‖v‖ ≤ v_max; ω in [ω₀ − α_max T, ω₀ + α_max T] ∩ [−ω_max, ω_max]. The
   current velocity and, when reachable, the stop sample are added.
2. **Forward simulation**: H steps of dt with θ' = ω, x' = R(θ) v (midpoint rule); the footprint
   clearance at each step is read from the distance field (O(1), whatever the number of points).
3. **Admissibility** (eq. 3.12): let dist be the distance travelled before the first rollout step
   whose footprint clearance is negative, t_c the time to it. Eq. 3.12 asks ‖v‖ ≤ √(2·dist·a_max)
   (able to stop before the obstacle); since a command is held for the decision period T before
   the next one can brake, the sample is kept iff ‖v‖T + ‖v‖²/(2a_max) ≤ dist, which implies
   eq. 3.12, and likewise |ω|T + ω²/(2α_max) ≤ |ω| t_c for the turn. A rollout without a hit is
   admissible (a valid configuration has a horizon longer than T plus the braking time). A
   centroid already too close admits only samples whose clearance never gets worse (moving away,
   sliding along, or the stop sample).
4. **Objective**: G = c_σ(c_κ heading + c_β clearance + c_λ velocity) (eq. 3.13, as a cost) plus
   the §3.2 terms oscillation, obstacle, goal-front, alignment, path, goal, and an agreement term
   (distance to the mean of the graph neighbours' broadcast DWA velocities beyond one window
   step a_max·T, once that mean is above 0.05 m/s, which keeps robots that see the world slightly
   differently from choosing different ways around without making the group's last velocity an
   inertia); the admissible sample with the least cost is chosen (ties: the first). Every term
   is normalised to about [0, 1]; docs/controller.md lists the formulas.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

(
    V_MAX,
    A_MAX,
    W_MAX,
    ALPHA_MAX,
    PERIOD,
    HORIZON,
    DT,
    FOOTPRINT,
    CLEAR_MAX,
    DECAY,
    FORWARD,
    PATH_SCALE,
    N_VX,
    N_VY,
    N_W,
    HAS_PATH,
    W_SIGMA,
    W_HEADING,
    W_CLEARANCE,
    W_VELOCITY,
    W_OSCILLATION,
    W_OBSTACLE,
    W_GOAL_FRONT,
    W_ALIGNMENT,
    W_PATH,
    W_GOAL,
    W_AGREEMENT,
    N_DWA_PARAMS,
) = range(28)

#: Clearance reported outside the local costmap (m): unknown space counts as free.
FREE_CLEARANCE = 1e3


@njit(cache=True, error_model="numpy")
def make_samples(theta: float, vx0: float, vy0: float, w0: float, prm: np.ndarray) -> np.ndarray:
    """(S, 3) samples (v_x, v_y, ω) of the dynamic window, v in the virtual frame of heading θ.

    Args:
        theta: virtual centroid heading (rad).
        vx0, vy0: current (previous) DWA velocity in the world frame (m/s).
        w0: current ω (rad/s).
        prm: DWA parameter vector (indices above).
    """
    v_max = prm[V_MAX]
    reach = prm[A_MAX] * prm[PERIOD]
    ct = math.cos(theta)
    st = math.sin(theta)
    bx = ct * vx0 + st * vy0
    by = -st * vx0 + ct * vy0
    nvx = int(prm[N_VX])
    nvy = int(prm[N_VY])
    nw = int(prm[N_W])
    wlo = max(-prm[W_MAX], w0 - prm[ALPHA_MAX] * prm[PERIOD])
    whi = min(prm[W_MAX], w0 + prm[ALPHA_MAX] * prm[PERIOD])
    if wlo > whi:  # ω₀ outside the limits (limits changed): stay at the nearest limit
        wlo = whi = min(prm[W_MAX], max(-prm[W_MAX], w0))
    out = np.empty((nvx * nvy * nw + 2 * nw, 3))
    n = 0
    for a in range(nvx):
        fx = 0.0 if nvx == 1 else -1.0 + 2.0 * a / (nvx - 1)
        for b in range(nvy):
            fy = 0.0 if nvy == 1 else -1.0 + 2.0 * b / (nvy - 1)
            if fx * fx + fy * fy > 1.0 + 1e-12:
                continue
            sx = bx + reach * fx
            sy = by + reach * fy
            if sx * sx + sy * sy > v_max * v_max * (1.0 + 1e-12):
                continue
            for c in range(nw):
                out[n, 0] = sx
                out[n, 1] = sy
                out[n, 2] = 0.5 * (wlo + whi) if nw == 1 else wlo + (whi - wlo) * c / (nw - 1)
                n += 1
    keep_ok = bx * bx + by * by <= v_max * v_max * (1.0 + 1e-12)
    stop_ok = bx * bx + by * by <= reach * reach
    for c in range(nw):
        w = 0.5 * (wlo + whi) if nw == 1 else wlo + (whi - wlo) * c / (nw - 1)
        if keep_ok:
            out[n, 0] = bx
            out[n, 1] = by
            out[n, 2] = w
            n += 1
        if stop_ok:
            out[n, 0] = 0.0
            out[n, 1] = 0.0
            out[n, 2] = w
            n += 1
    return out[:n]


@njit(cache=True, inline="always", error_model="numpy")
def field_clearance(field: np.ndarray, x0: float, y0: float, res: float, x: float, y: float) -> float:
    """Distance-field value (m) of the cell containing (x, y); ``FREE_CLEARANCE`` outside the map."""
    c = math.floor((x - x0) / res)
    r = math.floor((y - y0) / res)
    if r < 0 or c < 0 or r >= field.shape[0] or c >= field.shape[1]:
        return FREE_CLEARANCE
    return field[r, c]


@njit(cache=True, error_model="numpy")
def path_query(
    x: float, y: float, path: np.ndarray, cum: np.ndarray, k0: int, k1: int
) -> tuple[float, float]:
    """Distance to the path and cost-to-go along it, over segments k0..k1−1 of ``path`` (P, 2).

    The cost-to-go of a point is min over segments of |x − q| + (L − s_q), with q its projection
    on the segment at arc length s_q and L the path length: the remaining path from the nearest
    point plus the way back to it.
    """
    total = cum[cum.shape[0] - 1]
    best_d = np.inf
    best_g = np.inf
    for k in range(k0, k1):
        ax = path[k, 0]
        ay = path[k, 1]
        dx = path[k + 1, 0] - ax
        dy = path[k + 1, 1] - ay
        den = dx * dx + dy * dy
        t = 0.0
        if den > 0.0:
            t = min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / den))
        qx = ax + t * dx
        qy = ay + t * dy
        d = math.sqrt((x - qx) ** 2 + (y - qy) ** 2)
        g = d + total - (cum[k] + t * (cum[k + 1] - cum[k]))
        best_d = min(best_d, d)
        best_g = min(best_g, g)
    return best_d, best_g


@njit(cache=True, error_model="numpy")
def evaluate(
    samples: np.ndarray,
    field: np.ndarray,
    fx0: float,
    fy0: float,
    fres: float,
    cx: float,
    cy: float,
    theta: float,
    vx0: float,
    vy0: float,
    w0: float,
    mx: float,
    my: float,
    path: np.ndarray,
    cum: np.ndarray,
    k0: int,
    k1: int,
    end: int,
    tx: float,
    ty: float,
    prm: np.ndarray,
    cost: np.ndarray,
    admissible: np.ndarray,
) -> None:
    """Roll every sample out and score it (eq. 3.12–3.13 and the §3.2 terms).

    Args:
        samples: (S, 3) from :func:`make_samples`.
        field: (H, W) clearance field (m) of the local costmap, lower-left corner (fx0, fy0), cell fres.
        cx, cy: centroid estimate (m); theta: virtual heading (rad).
        vx0, vy0, w0: previous command (world frame) and ω.
        mx, my: mean of the graph neighbours' broadcast DWA velocities (world frame), for the
            agreement term.
        path, cum, k0, k1: reference polyline, its arc lengths and the segment window to consider.
        end: where the window ends (``control.dwa_path.locate_batch``): 1 at a stop (a waypoint) at
            vertex k1, whose progress a rollout makes at its closest approach to it, not only at its
            end; 2 at the path's end; 0 short of both. With 1 or 2 the heading term scores the
            direction driven now toward the target seen from the centroid.
        tx, ty: heading target (a point ahead on the path, or the goal).
        prm: DWA parameter vector.
        cost: (S,) output, inf for inadmissible samples.
        admissible: (S,) bool output (eq. 3.12).
    """
    h = int(prm[HORIZON])
    dt = prm[DT]
    a_max = prm[A_MAX]
    al_max = prm[ALPHA_MAX]
    period = prm[PERIOD]
    v_max = prm[V_MAX]
    fp = prm[FOOTPRINT]
    reach = max(v_max * h * dt, 1e-9)
    has_path = prm[HAS_PATH] > 0.5
    at_stop = end == 1
    from_here = end != 0
    inv_res = 1.0 / fres
    nr = field.shape[0]
    nc = field.shape[1]
    clear0 = field_clearance(field, fx0, fy0, fres, cx, cy) - fp
    thr = min(0.0, clear0)
    _, g0 = path_query(cx, cy, path, cum, k0, k1)
    # brake into the end of the window: the goal, or the next stop (waypoint) when the window ends
    # there (control.dwa_path). A window that ends short of both is at least the rollout reach
    # v_max·H·dt + 0.5 m long, more than the braking distance v_max²/(2 a_max) while v_max ≤
    # 2 a_max H dt (4 m/s with the defaults), so there it asks for full speed as before.
    g_end_window = g0 - (cum[cum.shape[0] - 1] - cum[k1])
    # into a stop at a quarter of the deceleration, √(2 (a_max/4) g): the window changes the
    # velocity by a_max·T a decision and the target is a soft cost, so braking planned at a_max
    # (and at a_max/2) arrived too fast to turn (exp1: up to 0.43 m and 0.27 m off the square)
    v_target = min(v_max, math.sqrt((0.5 if at_stop else 2.0) * a_max * max(g_end_window, 0.0)))
    # a window ending at a stop: the stop point and the cost-to-go from it
    stop_x = path[k1, 0]
    stop_y = path[k1, 1]
    g_stop = cum[cum.shape[0] - 1] - cum[k1]
    sp0 = math.sqrt(vx0 * vx0 + vy0 * vy0)
    for s in range(samples.shape[0]):
        bx = samples[s, 0]
        by = samples[s, 1]
        w = samples[s, 2]
        speed = math.sqrt(bx * bx + by * by)
        x = cx
        y = cy
        # the midpoint heading θ + (k − ½) ω dt advances by ω dt per step: rotate instead of cos/sin
        cm = math.cos(theta + 0.5 * w * dt)
        sm = math.sin(theta + 0.5 * w * dt)
        cr = math.cos(w * dt)
        sr = math.sin(w * dt)
        dxs = (cm * bx - sm * by) * dt
        dys = (sm * bx + cm * by) * dt
        # the direction the centroid moves in until the next decision (the first rollout step)
        hx = cm * bx - sm * by
        hy = sm * bx + cm * by
        min_clear = np.inf
        hit = -1
        near2 = np.inf
        for k in range(1, h + 1):
            x += dxs
            y += dys
            if at_stop:
                near2 = min(near2, (x - stop_x) * (x - stop_x) + (y - stop_y) * (y - stop_y))
            col = math.floor((x - fx0) * inv_res)
            row = math.floor((y - fy0) * inv_res)
            cl = FREE_CLEARANCE
            if 0 <= row < nr and 0 <= col < nc:
                cl = field[row, col]
            cl -= fp
            if cl < thr - 1e-9 and hit < 0:
                hit = k
            if cl < min_clear:
                min_clear = cl
            dxs, dys = cr * dxs - sr * dys, sr * dxs + cr * dys
        th = theta + w * dt * h
        # max over the rollout of exp(−decay·clearance) is reached at the least clearance
        worst = math.exp(-prm[DECAY] * max(min_clear, 0.0))
        ok = True
        if hit > 0:
            if clear0 < 0.0:
                ok = False
            else:
                # stop before the hit, braking only after the decision period T
                t_c = (hit - 1) * dt
                dist = speed * t_c
                ok = (
                    speed * period + speed * speed / (2.0 * a_max) <= dist + 1e-12
                    and abs(w) <= 2.0 * al_max * (t_c - period) + 1e-12
                )
        admissible[s] = ok
        if not ok:
            cost[s] = np.inf
            continue
        # direction of travel at the end of the rollout
        ce = math.cos(th)
        se = math.sin(th)
        ex = ce * bx - se * by
        ey = se * bx + ce * by
        heading = 0.5
        fx = x
        fy = y
        if speed > 1e-9:
            ux = ex / speed
            uy = ey / speed
            fx = x + prm[FORWARD] * ux
            fy = y + prm[FORWARD] * uy
            # the final direction of travel toward the target seen from the rollout's end (a curved
            # rollout around an obstacle that ends facing the target scores well); when the window
            # ends at a stop or the goal, the direction driven now toward the target seen from
            # here: from the end, a rollout through a corner was scored as facing back to it (the
            # centroid crept up to every corner at about distance / horizon), and near the goal the
            # free ω let the turning rollouts' final direction aim the centroid sideways
            dx_ = ux
            dy_ = uy
            gx = tx - x
            gy = ty - y
            if from_here:
                dx_ = hx / speed
                dy_ = hy / speed
                gx = tx - cx
                gy = ty - cy
            gn = math.sqrt(gx * gx + gy * gy)
            heading = 0.0
            if gn > 1e-9:
                heading = math.acos(min(1.0, max(-1.0, (dx_ * gx + dy_ * gy) / gn))) / math.pi
        clear_term = 1.0 - min(max(min_clear, 0.0), prm[CLEAR_MAX]) / prm[CLEAR_MAX]
        vel_term = abs(speed - v_target) / v_max
        c = prm[W_SIGMA] * (
            prm[W_HEADING] * heading + prm[W_CLEARANCE] * clear_term + prm[W_VELOCITY] * vel_term
        )
        # oscillation: reversing the previous direction of travel, or flipping the turn
        osc = 0.0
        if speed > 1e-9 and sp0 > 1e-9:
            ct = math.cos(theta)
            st = math.sin(theta)
            wx = ct * bx - st * by
            wy = st * bx + ct * by
            osc = 0.5 * (1.0 - (wx * vx0 + wy * vy0) / (speed * sp0))
        if w * w0 < 0.0:
            osc += 0.25
        # and turning at all: ω turns only the virtual heading, so with no cost it wandered to its
        # limit and curved every rollout (the heading term then aimed the centroid sideways)
        osc += 0.5 * abs(w) / max(prm[W_MAX], 1e-9)
        c += prm[W_OSCILLATION] * osc + prm[W_OBSTACLE] * worst
        c += prm[W_GOAL_FRONT] * math.sqrt((tx - fx) ** 2 + (ty - fy) ** 2) / reach
        d_end, g_end = path_query(x, y, path, cum, k0, k1)
        if has_path:
            d_front, _ = path_query(fx, fy, path, cum, k0, k1)
            c += prm[W_ALIGNMENT] * d_front / prm[PATH_SCALE] + prm[W_PATH] * d_end / prm[PATH_SCALE]
        if at_stop:
            # the progress of the rollout's closest approach to the stop: with only its end point
            # counted, the best rollout ended at the stop after the whole horizon, so the centroid
            # crept up to every corner (speed ≈ distance / horizon)
            g_end = min(g_end, math.sqrt(near2) + g_stop)
        c += prm[W_GOAL] * (g_end - g0) / reach
        # only once the neighbours move: at rest a pull toward their velocity holds everyone still
        if prm[W_AGREEMENT] > 0.0 and mx * mx + my * my > 0.0025:
            ct = math.cos(theta)
            st = math.sin(theta)
            dvx = ct * bx - st * by - mx
            dvy = st * bx + ct * by - my
            # beyond one window step a_max·T: a pull toward the neighbours' last velocities is also a
            # pull toward the group's own last velocity, an inertia that outweighs heading and goal
            # when the path terms are off (exp2 without the planner circled past its goal)
            c += prm[W_AGREEMENT] * max(0.0, math.sqrt(dvx * dvx + dvy * dvy) - a_max * period) / v_max
        cost[s] = c


@njit(cache=True, error_model="numpy")
def choose(
    field: np.ndarray,
    fx0: float,
    fy0: float,
    fres: float,
    cx: float,
    cy: float,
    theta: float,
    vx0: float,
    vy0: float,
    w0: float,
    mx: float,
    my: float,
    path: np.ndarray,
    cum: np.ndarray,
    k0: int,
    k1: int,
    end: int,
    tx: float,
    ty: float,
    prm: np.ndarray,
) -> tuple[float, float, float, bool]:
    """The DWA decision: world velocity (v_x, v_y), ω, and whether an admissible sample existed.

    Without an admissible sample the centroid brakes as hard as the window allows (and keeps ω).
    Arguments as for :func:`evaluate`.
    """
    samples = make_samples(theta, vx0, vy0, w0, prm)
    n = samples.shape[0]
    cost = np.empty(n)
    adm = np.empty(n, dtype=np.bool_)
    evaluate(
        samples,
        field,
        fx0,
        fy0,
        fres,
        cx,
        cy,
        theta,
        vx0,
        vy0,
        w0,
        mx,
        my,
        path,
        cum,
        k0,
        k1,
        end,
        tx,
        ty,
        prm,
        cost,
        adm,
    )
    best = -1
    bc = np.inf
    for s in range(n):
        if adm[s] and cost[s] < bc:
            bc = cost[s]
            best = s
    if best < 0:
        sp = math.sqrt(vx0 * vx0 + vy0 * vy0)
        f = max(0.0, 1.0 - prm[A_MAX] * prm[PERIOD] / sp) if sp > 0.0 else 0.0
        return vx0 * f, vy0 * f, w0, False
    ct = math.cos(theta)
    st = math.sin(theta)
    bx = samples[best, 0]
    by = samples[best, 1]
    return ct * bx - st * by, st * bx + ct * by, samples[best, 2], True


@njit(cache=True, parallel=True, error_model="numpy")
def choose_batch(
    fields: np.ndarray,
    origins: np.ndarray,
    fres: float,
    centroids: np.ndarray,
    theta: np.ndarray,
    v0: np.ndarray,
    w0: np.ndarray,
    agree: np.ndarray,
    paths: np.ndarray,
    cums: np.ndarray,
    episode: np.ndarray,
    window: np.ndarray,
    targets: np.ndarray,
    active: np.ndarray,
    prm: np.ndarray,
    out_v: np.ndarray,
    out_w: np.ndarray,
    out_ok: np.ndarray,
) -> None:
    """:func:`choose` for R robots in parallel (the B·N robots of a batch, flattened).

    Args:
        fields: (R, H, W) clearance fields; origins: (R, 2) their lower-left corners.
        centroids: (R, 2) centroid estimates; theta: (R,); v0: (R, 2); w0: (R,).
        agree: (R, 2) mean of each robot's neighbours' broadcast DWA velocities.
        paths: (E, P, 2) reference polylines (padded), cums: (E, P) their arc lengths (padding
            repeats the last value); episode: (R,) int, which path robot r follows.
        window: (R, 3) int segment window [k0, k1) of its path per robot, and where it ends (1 at a
            stop, 2 at the path's end, 0 short of both; ``control.dwa_path.locate_batch``).
        targets: (R, 2) heading targets.
        active: (R,) bool, robots that decide now (the others keep their outputs).
        out_v: (R, 2), out_w: (R,), out_ok: (R,) outputs.
    """
    for r in prange(fields.shape[0]):
        if not active[r]:
            continue
        vx, vy, w, ok = choose(
            fields[r],
            origins[r, 0],
            origins[r, 1],
            fres,
            centroids[r, 0],
            centroids[r, 1],
            theta[r],
            v0[r, 0],
            v0[r, 1],
            w0[r],
            agree[r, 0],
            agree[r, 1],
            paths[episode[r]],
            cums[episode[r]],
            window[r, 0],
            window[r, 1],
            window[r, 2],
            targets[r, 0],
            targets[r, 1],
            prm,
        )
        out_v[r, 0] = vx
        out_v[r, 1] = vy
        out_w[r] = w
        out_ok[r] = ok

"""One DWA decision for the formation centroid (thesis §2.1.1, §3.2, eq. 3.12–3.13): every sample of
the dynamic window (:mod:`.window`) rolled out on the robot's costmap (:mod:`.costmap`), checked
for admissibility, scored; the cheapest admissible sample is chosen.

1. **Forward simulation** (:func:`rollout`): H steps of dt with θ' = ω, x' = R(θ) v (midpoint
   rule); the footprint clearance at each step is read from the distance field (O(1), whatever the
   number of points).
2. **Admissibility** (eq. 3.12, :func:`admissible`): let dist be the distance travelled before the
   first rollout step whose footprint clearance is negative, t_c the time to it. Eq. 3.12 asks
   ‖v‖ ≤ √(2·dist·a_max) (able to stop before the obstacle); since a command is held for the
   decision period T before the next one can brake, the sample is kept iff
   ‖v‖T + ‖v‖²/(2a_max) ≤ dist, which implies eq. 3.12, and likewise |ω|T + ω²/(2α_max) ≤ |ω| t_c
   for the turn. A rollout without a hit is admissible (a valid configuration has a horizon longer
   than T plus the braking time). A centroid already too close admits only samples whose clearance
   never gets worse (moving away, sliding along, or the stop sample).
3. **Objective** (:func:`sample_cost`): G = c_σ(c_κ heading + c_β clearance + c_λ velocity) (eq.
   3.13, as a cost) plus the §3.2 terms oscillation, obstacle, goal-front, alignment, path, goal,
   and an agreement term (distance to the mean of the graph neighbours' broadcast DWA velocities
   beyond one window step a_max·T, once that mean is above 0.05 m/s, which keeps robots that see
   the world slightly differently from choosing different ways around without making the group's
   last velocity an inertia); the admissible sample with the least cost is chosen (ties: the
   first). Every term is normalised to about [0, 1]; docs/controller.md lists the formulas.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control.dwa.costmap import FREE_CLEARANCE, field_clearance
from omniform.control.dwa.params import (
    A_MAX,
    ALPHA_MAX,
    CLEAR_MAX,
    DECAY,
    DT,
    FOOTPRINT,
    FORWARD,
    HAS_PATH,
    HORIZON,
    PATH_SCALE,
    PERIOD,
    V_MAX,
    W_AGREEMENT,
    W_ALIGNMENT,
    W_CLEARANCE,
    W_GOAL,
    W_GOAL_FRONT,
    W_HEADING,
    W_MAX,
    W_OBSTACLE,
    W_OSCILLATION,
    W_PATH,
    W_SIGMA,
    W_VELOCITY,
)
from omniform.control.dwa.window import make_samples
from omniform.core.jit import njit_borrowed


@njit_borrowed()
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


@njit_borrowed(inline="always")
def rollout(
    bx: float, by: float, w: float, theta: float, cx: float, cy: float, field: np.ndarray, fx0: float,
    fy0: float, inv_res: float, thr: float, stop_x: float, stop_y: float, at_stop: bool, prm: np.ndarray,
) -> tuple[float, float, float, float, float, int, float]:
    """Forward simulation of the sample (b_x, b_y, ω) (virtual frame) from the centroid (cx, cy).

    Args:
        theta: virtual heading (rad); field, fx0, fy0, inv_res: the costmap, its corner and 1/cell.
        thr: clearance below which a step counts as a hit (min(0, clearance at the start)).
        stop_x, stop_y, at_stop: the stop the window ends at, when it does (closest approach).

    Returns:
        (x, y) the end point; (h_x, h_y) the world velocity of the first step; the least footprint
        clearance (m); the first step that hit (−1: none); the squared closest approach to the
        stop (inf unless ``at_stop``).
    """
    h = int(prm[HORIZON])
    dt = prm[DT]
    fp = prm[FOOTPRINT]
    nr = field.shape[0]
    nc = field.shape[1]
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
    return x, y, hx, hy, min_clear, hit, near2


@njit_borrowed(inline="always")
def admissible(speed: float, w: float, hit: int, clear0: float, prm: np.ndarray) -> bool:
    """Eq. 3.12 with the decision delay: able to stop (and stop turning) before the first hit,
    braking only after the decision period T; from a start already too close (``clear0`` < 0) only
    rollouts that never hit."""
    if hit <= 0:
        return True
    if clear0 < 0.0:
        return False
    t_c = (hit - 1) * prm[DT]
    dist = speed * t_c
    period = prm[PERIOD]
    return (
        speed * period + speed * speed / (2.0 * prm[A_MAX]) <= dist + 1e-12
        and abs(w) <= 2.0 * prm[ALPHA_MAX] * (t_c - period) + 1e-12
    )


@njit_borrowed(inline="always")
def heading_cost(
    ux: float, uy: float, hx: float, hy: float, speed: float, x: float, y: float, cx: float, cy: float,
    tx: float, ty: float, from_here: bool,
) -> float:
    """Heading term (eq. 3.13, c_κ) in [0, 1]: the angle / π between the final direction of travel
    (ux, uy) and the target seen from the rollout's end (x, y) — a curved rollout around an obstacle
    that ends facing the target scores well; ``from_here`` (the window ends at a stop or the goal):
    between the direction driven now (hx, hy)/speed and the target seen from the centroid. From the
    end, a rollout through a corner was scored as facing back to it (the centroid crept up to every
    corner at about distance / horizon), and near the goal the free ω let the turning rollouts'
    final direction aim the centroid sideways."""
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
    if gn > 1e-9:
        return math.acos(min(1.0, max(-1.0, (dx_ * gx + dy_ * gy) / gn))) / math.pi
    return 0.0


@njit_borrowed(inline="always")
def oscillation_cost(
    bx: float, by: float, w: float, speed: float, theta: float, vx0: float, vy0: float, w0: float,
    sp0: float, prm: np.ndarray,
) -> float:
    """Oscillation term (§3.2): reversing the previous direction of travel, flipping the turn, and
    turning at all — ω turns only the virtual heading, so with no cost it wandered to its limit and
    curved every rollout (the heading term then aimed the centroid sideways)."""
    osc = 0.0
    if speed > 1e-9 and sp0 > 1e-9:
        ct = math.cos(theta)
        st = math.sin(theta)
        wx = ct * bx - st * by
        wy = st * bx + ct * by
        osc = 0.5 * (1.0 - (wx * vx0 + wy * vy0) / (speed * sp0))
    if w * w0 < 0.0:
        osc += 0.25
    osc += 0.5 * abs(w) / max(prm[W_MAX], 1e-9)
    return osc


@njit_borrowed(inline="always")
def sample_cost(
    bx: float, by: float, w: float, speed: float, end: tuple[float, float, float, float, float, float],
    cx: float, cy: float, theta: float, prev: tuple[float, float, float, float, float, float],
    path: np.ndarray, cum: np.ndarray, window: tuple[int, int, int], tx: float, ty: float,
    goal: tuple[float, float, float], prm: np.ndarray,
) -> float:
    """The cost of an admissible sample (eq. 3.13 and the §3.2 terms; docs/controller.md).

    Args:
        bx, by, w: the sample (virtual frame, m/s and rad/s); speed: ‖(b_x, b_y)‖.
        end: its rollout's (x, y, h_x, h_y, least clearance, squared closest approach to the stop)
            from :func:`rollout`.
        cx, cy, theta: centroid estimate and virtual heading.
        prev: (v_x0, v_y0, ω0, ‖v0‖, m_x, m_y): the previous command and the neighbours' mean.
        path, cum, window: the reference, its arc lengths and the window (k0, k1, end).
        tx, ty: heading target; goal: (g0 cost-to-go at the centroid, target speed, reach).
    """
    x, y, hx, hy, min_clear, near2 = end
    vx0, vy0, w0, sp0, mx, my = prev
    k0, k1, where = window
    g0, v_target, reach = goal
    v_max = prm[V_MAX]
    # max over the rollout of exp(−decay·clearance) is reached at the least clearance
    worst = math.exp(-prm[DECAY] * max(min_clear, 0.0))
    # direction of travel at the end of the rollout
    th = theta + w * prm[DT] * int(prm[HORIZON])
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
        heading = heading_cost(ux, uy, hx, hy, speed, x, y, cx, cy, tx, ty, where != 0)
    clear_term = 1.0 - min(max(min_clear, 0.0), prm[CLEAR_MAX]) / prm[CLEAR_MAX]
    vel_term = abs(speed - v_target) / v_max
    c = prm[W_SIGMA] * (prm[W_HEADING] * heading + prm[W_CLEARANCE] * clear_term + prm[W_VELOCITY] * vel_term)
    osc = oscillation_cost(bx, by, w, speed, theta, vx0, vy0, w0, sp0, prm)
    c += prm[W_OSCILLATION] * osc + prm[W_OBSTACLE] * worst
    c += prm[W_GOAL_FRONT] * math.sqrt((tx - fx) ** 2 + (ty - fy) ** 2) / reach
    d_end, g_end = path_query(x, y, path, cum, k0, k1)
    if prm[HAS_PATH] > 0.5:
        d_front, _ = path_query(fx, fy, path, cum, k0, k1)
        c += prm[W_ALIGNMENT] * d_front / prm[PATH_SCALE] + prm[W_PATH] * d_end / prm[PATH_SCALE]
    if where == 1:
        # the progress of the rollout's closest approach to the stop: with only its end point
        # counted, the best rollout ended at the stop after the whole horizon, so the centroid
        # crept up to every corner (speed ≈ distance / horizon)
        g_end = min(g_end, math.sqrt(near2) + (cum[cum.shape[0] - 1] - cum[k1]))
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
        c += prm[W_AGREEMENT] * max(0.0, math.sqrt(dvx * dvx + dvy * dvy) - prm[A_MAX] * prm[PERIOD]) / v_max
    return c


@njit_borrowed()
def evaluate(
    samples: np.ndarray, field: np.ndarray, fx0: float, fy0: float, fres: float, cx: float, cy: float,
    theta: float, vx0: float, vy0: float, w0: float, mx: float, my: float, path: np.ndarray,
    cum: np.ndarray, k0: int, k1: int, end: int, tx: float, ty: float, prm: np.ndarray, cost: np.ndarray,
    admissible_out: np.ndarray,
) -> None:
    """Roll every sample out and score it (eq. 3.12–3.13 and the §3.2 terms).

    Args:
        samples: (S, 3) from :func:`~omniform.control.dwa.window.make_samples`.
        field: (H, W) clearance field (m) of the local costmap, lower-left corner (fx0, fy0), cell fres.
        cx, cy: centroid estimate (m); theta: virtual heading (rad).
        vx0, vy0, w0: previous command (world frame) and ω.
        mx, my: mean of the graph neighbours' broadcast DWA velocities (world frame), for the
            agreement term.
        path, cum, k0, k1: reference polyline, its arc lengths and the segment window to consider.
        end: where the window ends (``control.dwa.path.locate``): 1 at a stop (a waypoint) at
            vertex k1, whose progress a rollout makes at its closest approach to it, not only at its
            end; 2 at the path's end; 0 short of both. With 1 or 2 the heading term scores the
            direction driven now toward the target seen from the centroid.
        tx, ty: heading target (a point ahead on the path, or the goal).
        prm: DWA parameter vector.
        cost: (S,) output, inf for inadmissible samples.
        admissible_out: (S,) bool output (eq. 3.12).
    """
    a_max = prm[A_MAX]
    v_max = prm[V_MAX]
    reach = max(v_max * int(prm[HORIZON]) * prm[DT], 1e-9)
    at_stop = end == 1
    inv_res = 1.0 / fres
    clear0 = field_clearance(field, fx0, fy0, fres, cx, cy) - prm[FOOTPRINT]
    thr = min(0.0, clear0)
    _, g0 = path_query(cx, cy, path, cum, k0, k1)
    # brake into the end of the window: the goal, or the next stop (waypoint) when the window ends
    # there (control.dwa.path). A window that ends short of both is at least the rollout reach
    # v_max·H·dt + 0.5 m long, more than the braking distance v_max²/(2 a_max) while v_max ≤
    # 2 a_max H dt (4 m/s with the defaults), so there it asks for full speed as before.
    g_end_window = g0 - (cum[cum.shape[0] - 1] - cum[k1])
    # into a stop at a quarter of the deceleration, √(2 (a_max/4) g): the window changes the
    # velocity by a_max·T a decision and the target is a soft cost, so braking planned at a_max
    # (and at a_max/2) arrived too fast to turn (exp1: up to 0.43 m and 0.27 m off the square)
    v_target = min(v_max, math.sqrt((0.5 if at_stop else 2.0) * a_max * max(g_end_window, 0.0)))
    prev = (vx0, vy0, w0, math.sqrt(vx0 * vx0 + vy0 * vy0), mx, my)
    for s in range(samples.shape[0]):
        bx = samples[s, 0]
        by = samples[s, 1]
        w = samples[s, 2]
        x, y, hx, hy, min_clear, hit, near2 = rollout(
            bx, by, w, theta, cx, cy, field, fx0, fy0, inv_res, thr, path[k1, 0], path[k1, 1], at_stop, prm
        )
        speed = math.sqrt(bx * bx + by * by)
        ok = admissible(speed, w, hit, clear0, prm)
        admissible_out[s] = ok
        if not ok:
            cost[s] = np.inf
            continue
        cost[s] = sample_cost(
            bx, by, w, speed, (x, y, hx, hy, min_clear, near2), cx, cy, theta, prev, path, cum, (k0, k1, end),
            tx, ty, (g0, v_target, reach), prm,
        )


@njit(cache=True, nogil=True, error_model="numpy")
def choose(
    field: np.ndarray, fx0: float, fy0: float, fres: float, cx: float, cy: float, theta: float, vx0: float,
    vy0: float, w0: float, mx: float, my: float, path: np.ndarray, cum: np.ndarray, k0: int, k1: int,
    end: int, tx: float, ty: float, prm: np.ndarray,
) -> tuple[float, float, float, bool]:
    """The DWA decision: world velocity (v_x, v_y) in m/s, ω in rad/s, and whether an admissible
    sample existed.

    Without an admissible sample the centroid brakes as hard as the window allows (and keeps ω).
    Arguments as for :func:`evaluate`.
    """
    samples = make_samples(theta, vx0, vy0, w0, prm)
    n = samples.shape[0]
    cost = np.empty(n)
    adm = np.empty(n, dtype=np.bool_)
    evaluate(
        samples, field, fx0, fy0, fres, cx, cy, theta, vx0, vy0, w0, mx, my, path, cum, k0, k1, end, tx, ty,
        prm, cost, adm,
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

"""The kinematic payload check of the 2D engines (docs/transport.md).

A payload (``payload`` scenario key) rests on the supporting robots S. Its footprint and the robots'
places under it, q_i (M, 2), are fixed in the payload's frame at loading (the desired positions
relative to the payload's centre, ``config.payload.plate_frame``). Every step:

1. **Support pose.** The rigid motion (R, c) that best carries the places q_i onto the robots'
   positions p_i (least squares, 2D Procrustes/Kabsch): θ = atan2(Σ (q_i − q̄) × (p_i − p̄),
   Σ (q_i − q̄)·(p_i − p̄)), c = p̄ − R q̄. Where friction holds, the payload moves with it.
2. **Friction.** The payload's velocity w follows the support's velocity v_c = Δc/Δt with an
   acceleration of at most μ g (static friction holds below it, the payload slides at μ g above it):
   w ← w + clip(v_c − w, μ g Δt), x ← x + w Δt. The slip x − c stays constant while friction holds.
3. **Contacts.** Each robot's place in the payload's frame, y_i = Rᵀ (p_i − x). The payload drops
   when a supporting robot's centre leaves the footprint (|y_ix| > L/2 or |y_iy| > W/2; cause
   ``footprint``) or the centre of mass (the origin of that frame) leaves the convex hull of the
   y_i (cause ``support``). After a drop nothing is updated.

Per episode: ``payload_max_offset`` = max over time and robots of ‖y_i − q_i‖ (how far the payload
moved relative to a supporting robot: formation deformation and slip together), ``payload_max_slip``
= max ‖x − c‖, ``payload_min_margin`` the least distance to either drop condition (m), and
``payload_max_tilt`` = 0: the 2D check has no tilt. Everything is computed from the robots'
positions, the state the engines already hold; nothing is done without a payload.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from omniform.config import Scenario

# parameter vector
ENABLED, HX, HY, MU_G, DT = range(5)
PRM_SIZE = 5
# per-episode state
X, Y, WX, WY, CX, CY, TH, MAX_OFF, MAX_SLIP, MIN_MARGIN, DROPPED, DROP_STEP, CAUSE = range(13)
STATE_SIZE = 13
CAUSE_NONE, CAUSE_FOOTPRINT, CAUSE_SUPPORT, CAUSE_FLOOR = 0, 1, 2, 3
CAUSE_NAMES = (None, "footprint", "support", "floor")


def payload_tables_off() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tables of :func:`payload_tables` for no payload (prm[ENABLED] = 0, placeholders)."""
    return np.zeros(PRM_SIZE), np.zeros(1, dtype=np.int64), np.zeros((1, 2))


def payload_tables(s: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(prm (PRM_SIZE,), support (M,) int64 robot indices, q (M, 2) their places under the payload
    in m) of a scenario with a payload."""
    pl = s.payload
    if pl is None:
        return payload_tables_off()
    prm = np.zeros(PRM_SIZE)
    from omniform.config.payload import plate_frame, support_robots

    prm[ENABLED] = 1.0
    prm[HX] = float(pl.size[0]) / 2
    prm[HY] = float(pl.size[1]) / 2
    prm[MU_G] = pl.friction_accel
    prm[DT] = float(s.sim.dt)
    idx = np.asarray(support_robots(s), dtype=np.int64)
    return prm, idx, np.ascontiguousarray(plate_frame(s))


@njit(cache=True, inline="always", error_model="numpy")
def support_depth(pts: np.ndarray, idx: np.ndarray, x: float, y: float, th: float) -> float:
    """Depth (m) of the point (x, y) in the convex hull of the points pts[idx] (pts (N, 2), idx
    (M,)), measured in the frame at (x, y) turned by th: the least distance to a hull edge, > 0
    inside, <= 0 on or outside (0 for a hull without area).

    Gift wrapping (Jarvis march) over the points, computed in place: it allocates nothing, so the
    fused kernel can call it every step; M·h work for h hull vertices.
    """
    m = idx.shape[0]
    c = math.cos(th)
    s = math.sin(th)
    start = 0
    sx, sy = _local(pts, idx[0], x, y, c, s)
    for k in range(1, m):
        jx, jy = _local(pts, idx[k], x, y, c, s)
        if jx < sx or (jx == sx and jy < sy):
            start, sx, sy = k, jx, jy
    depth = math.inf
    cur, ax, ay = start, sx, sy
    for _ in range(m):
        nxt = (cur + 1) % m
        bx, by = _local(pts, idx[nxt], x, y, c, s)
        for k in range(m):
            jx, jy = _local(pts, idx[k], x, y, c, s)
            cr = (bx - ax) * (jy - ay) - (by - ay) * (jx - ax)
            farther = (jx - ax) ** 2 + (jy - ay) ** 2 > (bx - ax) ** 2 + (by - ay) ** 2
            if cr < 0.0 or (cr == 0.0 and farther):
                nxt, bx, by = k, jx, jy
        ex = bx - ax
        ey = by - ay
        length = math.sqrt(ex * ex + ey * ey)
        if length == 0.0:
            return 0.0  # every point in one place: no area
        # counter-clockwise hull: the inside is on the left of every edge
        depth = min(depth, (ex * (0.0 - ay) - ey * (0.0 - ax)) / length)
        cur, ax, ay = nxt, bx, by
        if cur == start:
            break
    return depth


@njit(cache=True, inline="always", error_model="numpy")
def _local(pts: np.ndarray, j: int, x: float, y: float, c: float, s: float) -> tuple[float, float]:
    """Point j of pts (N, 2) in the frame at (x, y) with axes (c, s), (−s, c)."""
    dx = pts[j, 0] - x
    dy = pts[j, 1] - y
    return c * dx + s * dy, -s * dx + c * dy


@njit(cache=True, inline="always", error_model="numpy")
def support_pose(p: np.ndarray, idx: np.ndarray, q: np.ndarray) -> tuple[float, float, float]:
    """(c_x, c_y, θ): the rigid motion carrying the places q (M, 2) best onto p[idx] (least squares)."""
    m = idx.shape[0]
    px = 0.0
    py = 0.0
    qx = 0.0
    qy = 0.0
    for k in range(m):
        px += p[idx[k], 0] / m
        py += p[idx[k], 1] / m
        qx += q[k, 0] / m
        qy += q[k, 1] / m
    sc = 0.0
    ss = 0.0
    for k in range(m):
        ax = q[k, 0] - qx
        ay = q[k, 1] - qy
        bx = p[idx[k], 0] - px
        by = p[idx[k], 1] - py
        sc += ax * bx + ay * by
        ss += ax * by - ay * bx
    th = math.atan2(ss, sc)
    c = math.cos(th)
    s = math.sin(th)
    return px - (c * qx - s * qy), py - (s * qx + c * qy), th


@njit(cache=True, inline="always", error_model="numpy")
def payload_step(
    step: int, p: np.ndarray, prm: np.ndarray, idx: np.ndarray, q: np.ndarray, st: np.ndarray
) -> None:
    """Advance one episode's payload state ``st`` (STATE_SIZE,) to step ``step`` given the robots'
    positions p (N, 2) m; step 0 loads the payload at the support pose, at rest."""
    if st[DROPPED] > 0.5 and step > 0:
        return
    cx, cy, th = support_pose(p, idx, q)
    if step == 0:
        for a in range(STATE_SIZE):
            st[a] = 0.0
        st[X], st[Y], st[CX], st[CY] = cx, cy, cx, cy
        st[MIN_MARGIN] = math.inf
    dt = prm[DT]
    dvx = (cx - st[CX]) / dt - st[WX]
    dvy = (cy - st[CY]) / dt - st[WY]
    dv = math.sqrt(dvx * dvx + dvy * dvy)
    lim = prm[MU_G] * dt
    if dv > lim:
        dvx *= lim / dv
        dvy *= lim / dv
    st[WX] += dvx
    st[WY] += dvy
    st[X] += st[WX] * dt
    st[Y] += st[WY] * dt
    st[CX], st[CY], st[TH] = cx, cy, th
    st[MAX_SLIP] = max(st[MAX_SLIP], math.sqrt((st[X] - cx) ** 2 + (st[Y] - cy) ** 2))
    contact_check(step, p, idx, q, prm[HX], prm[HY], st[X], st[Y], th, st)


@njit(cache=True, inline="always", error_model="numpy")
def contact_check(
    step: int,
    p: np.ndarray,
    idx: np.ndarray,
    q: np.ndarray,
    hx: float,
    hy: float,
    x: float,
    y: float,
    th: float,
    st: np.ndarray,
) -> None:
    """The drop conditions for the payload at pose (x, y, th) over robots p[idx] (N, 2): updates
    MAX_OFF, MIN_MARGIN and, on a drop, DROPPED, DROP_STEP, CAUSE of ``st``."""
    c = math.cos(th)
    s = math.sin(th)
    foot = math.inf
    for k in range(idx.shape[0]):
        lx, ly = _local(p, idx[k], x, y, c, s)
        st[MAX_OFF] = max(st[MAX_OFF], math.sqrt((lx - q[k, 0]) ** 2 + (ly - q[k, 1]) ** 2))
        foot = min(foot, hx - abs(lx), hy - abs(ly))
    depth = support_depth(p, idx, x, y, th)
    st[MIN_MARGIN] = min(st[MIN_MARGIN], foot, depth)
    if foot < 0.0 or depth < 0.0:
        st[DROPPED] = 1.0
        st[DROP_STEP] = step
        st[CAUSE] = CAUSE_FOOTPRINT if foot < 0.0 else CAUSE_SUPPORT


@njit(cache=True, inline="always", error_model="numpy")
def carried(step: int, p: np.ndarray, carry: tuple, running: bool) -> bool:
    """The fused kernel's call: :func:`payload_step` on ``carry`` = (prm, support, q, state) when a
    payload is set; returns ``running`` (whether the scorer keeps the episode going)."""
    prm, idx, q, st = carry
    if prm[ENABLED] > 0.5:
        payload_step(step, p, prm, idx, q, st)
    return running


def payload_summary(st: np.ndarray, dt: float) -> dict[str, Any]:
    """The run summary's payload keys of one episode from its state (STATE_SIZE,); ``dt`` the step (s).

    ``payload_dropped`` (bool), ``payload_drop_time`` (s) and ``payload_drop_cause`` (``footprint``
    | ``support`` | ``floor``, None while carried), ``payload_max_offset`` (m), ``payload_max_slip``
    (m), ``payload_min_margin`` (m; negative at the drop), ``payload_max_tilt`` (deg; 0 in 2D).
    """
    dropped = bool(st[DROPPED] > 0.5)
    margin = float(st[MIN_MARGIN])
    return {
        "payload_dropped": dropped,
        "payload_drop_time": float(st[DROP_STEP]) * dt if dropped else None,
        "payload_drop_cause": CAUSE_NAMES[int(st[CAUSE])] if dropped else None,
        "payload_max_offset": float(st[MAX_OFF]),
        "payload_max_slip": float(st[MAX_SLIP]),
        "payload_min_margin": margin if math.isfinite(margin) else None,
        "payload_max_tilt": 0.0,
    }


@njit(cache=True, nogil=True, error_model="numpy")
def payload_batch(
    step: int,
    p: np.ndarray,
    running: np.ndarray,
    prm: np.ndarray,
    idx: np.ndarray,
    q: np.ndarray,
    st: np.ndarray,
) -> None:
    """:func:`payload_step` for every running episode of a batch (p (B, N, 2), running (B,) bool,
    st (B, STATE_SIZE)): the stepped engine's form."""
    for b in range(p.shape[0]):
        if running[b]:
            payload_step(step, p[b], prm, idx, q, st[b])


def payload_track(
    positions: np.ndarray, dt: float, tables: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> np.ndarray:
    """The payload check replayed over a logged trajectory: positions (T, N, 2) every ``dt`` s;
    returns (T, 3): the largest offset ‖y_i − q_i‖ (m), the margin to a drop (m) and the slip ‖x − c‖
    (m) at each row (NaN after a drop). For figures; the engines' own check runs every step."""
    prm, idx, q = tables
    prm = prm.copy()
    prm[DT] = dt
    st = np.zeros(STATE_SIZE)
    out = np.full((positions.shape[0], 3), np.nan)
    for k in range(positions.shape[0]):
        if st[DROPPED] > 0.5:
            break
        st[MAX_OFF] = 0.0
        st[MIN_MARGIN] = math.inf
        payload_step(k, np.ascontiguousarray(positions[k]), prm, idx, q, st)
        out[k] = st[MAX_OFF], st[MIN_MARGIN], math.hypot(st[X] - st[CX], st[Y] - st[CY])
    return out

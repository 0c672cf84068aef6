"""The terms of the thesis' reactive control law, one robot at a time, from local information (SPEC §2).

u_i = u_i^f + u_i^g + u_i^o (eq. 3.2). Every function here takes what robot i can sense or is
told by its graph neighbours: relative neighbour positions p_j − p_i, the vectors p_i − p*_{i,k}
from obstacle boundary points to the robot, the neighbours' broadcast ζ_j, and its own estimate of
the centroid error. Nothing here sees another robot's absolute state.

The functions are ``@njit`` and inlined into the one per-robot step of the law,
:func:`omniform.control.reactive.step.robot_step`, which every backend calls. Arrays use K for the
number of neighbour slots (only the first ``count`` are used) and M for obstacle points.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control import params as P  # noqa: N812


@njit(cache=True, inline="always", error_model="numpy")
def formation_term(
    rel: np.ndarray, desired_rel: np.ndarray, w: np.ndarray, count: int, c_f: float
) -> tuple[float, float]:
    """Formation term u_i^f = c_f Σ_j w_ij ((p_j − p_i) − (p*_j − p*_i)) (eq. 3.3).

    Args:
        rel: (K, 2) measured p_j − p_i of the neighbours.
        desired_rel: (K, 2) desired p*_j − p*_i.
        w: (K,) edge weights w_ij.
        count: number of valid neighbour rows.
        c_f: formation gain (1/s).
    """
    ux = 0.0
    uy = 0.0
    for k in range(count):
        ux += w[k] * (rel[k, 0] - desired_rel[k, 0])
        uy += w[k] * (rel[k, 1] - desired_rel[k, 1])
    return c_f * ux, c_f * uy


@njit(cache=True, inline="always", error_model="numpy")
def point_push(
    ax: float,
    ay: float,
    dx: float,
    dy: float,
    safe_distance: float,
    continuous: bool,
    tangential: float,
    gn: float,
    goal_dx: float,
    goal_dy: float,
) -> tuple[float, float]:
    """The running sum (ax, ay) of :func:`avoidance_input` (before the gain c_α) with one boundary
    point's α_i^k added, for the vector (dx, dy) = p_i − p*_{i,k}; ``gn``: the goal direction's
    norm (0: no tangent side). Unchanged beyond ``safe_distance`` (and at the point itself)."""
    d = math.sqrt(dx * dx + dy * dy)
    if d > safe_distance or d < 1e-9:
        return ax, ay
    mag = 1.0 / d
    if continuous:
        mag -= d / (safe_distance * safe_distance)
    nx = dx / d
    ny = dy / d
    ax += mag * nx
    ay += mag * ny
    if tangential > 0.0 and gn > 0.0:
        tx = -ny
        ty = nx
        if tx * goal_dx + ty * goal_dy < 0.0:
            tx = -tx
            ty = -ty
        ax += tangential * mag * tx
        ay += tangential * mag * ty
    return ax, ay


@njit(cache=True, inline="always", error_model="numpy")
def avoidance_input(
    away: np.ndarray,
    count: int,
    safe_distance: float,
    c_alpha: float,
    continuous: bool,
    tangential: float,
    goal_dx: float,
    goal_dy: float,
) -> tuple[float, float]:
    """Avoidance input u_{α_i} = c_α Σ_k α_i^k (eq. 3.7/3.10).

    Thesis form: α_i^k = (p_i − p*_{i,k})/d² for d ≤ R_safe, else 0, which jumps from 0 to 1/R_safe
    at the safe distance. With ``continuous`` the magnitude is 1/d − d/R_safe², zero at R_safe and
    the same 1/d singularity at the boundary. ``tangential`` adds that share of the magnitude along
    the boundary tangent on the side of the goal direction, so a robot whose goal lies straight
    behind an obstacle slides around it instead of stalling.

    Args:
        away: (M, 2) vectors p_i − p*_{i,k} from each obstacle's closest boundary point to the robot.
        count: number of valid rows.
        safe_distance: R_safe in m.
        c_alpha: gain c_α (m²/s).
        continuous: use the continuous magnitude.
        tangential: share of the tangential component (0 = thesis).
        goal_dx, goal_dy: direction toward the goal (need not be normalized).
    """
    ax = 0.0
    ay = 0.0
    # the goal direction's norm only decides whether there is a tangent side to take
    gn = math.sqrt(goal_dx * goal_dx + goal_dy * goal_dy) if tangential > 0.0 and count > 0 else 0.0
    for k in range(count):
        ax, ay = point_push(
            ax, ay, away[k, 0], away[k, 1], safe_distance, continuous, tangential, gn, goal_dx, goal_dy
        )
    return c_alpha * ax, c_alpha * ay


@njit(cache=True, inline="always", error_model="numpy")
def zeta_rate(
    zx: float,
    zy: float,
    zeta_nbr: np.ndarray,
    w: np.ndarray,
    count: int,
    c_zeta: float,
    alpha_x: float,
    alpha_y: float,
    leak: float,
) -> tuple[float, float]:
    """ζ_i' = c_ζ Σ_j w_ij (ζ_j − ζ_i) + u_{α_i} − λ ζ_i (eq. 3.9; λ = ``leak``, 0 in the thesis).

    Args:
        zx, zy: own ζ_i.
        zeta_nbr: (K, 2) neighbours' broadcast ζ_j.
        w: (K,) edge weights.
        count: number of valid neighbour rows.
        c_zeta: diffusion gain (1/s).
        alpha_x, alpha_y: u_{α_i} from :func:`avoidance_input`.
        leak: λ in 1/s; without it Σζ never decays after an encounter.
    """
    dx = 0.0
    dy = 0.0
    for k in range(count):
        dx += w[k] * (zeta_nbr[k, 0] - zx)
        dy += w[k] * (zeta_nbr[k, 1] - zy)
    return zeta_rate_of(dx, dy, zx, zy, c_zeta, alpha_x, alpha_y, leak)


@njit(cache=True, inline="always", error_model="numpy")
def zeta_rate_of(
    dx: float, dy: float, zx: float, zy: float, c_zeta: float, alpha_x: float, alpha_y: float, leak: float
) -> tuple[float, float]:
    """ζ_i' of :func:`zeta_rate` from the diffusion sum (dx, dy) = Σ_j w_ij (ζ_j − ζ_i)."""
    return c_zeta * dx + alpha_x - leak * zx, c_zeta * dy + alpha_y - leak * zy


@njit(cache=True, inline="always", error_model="numpy")
def group_term(
    ex: float,
    ey: float,
    gamma_x: float,
    gamma_y: float,
    rho_x: float,
    rho_y: float,
    c_p: float,
    c_i: float,
    c_d: float,
) -> tuple[float, float]:
    """Group term u^g = −c_P e + c_I γ − c_D ρ on the centroid error e = p_cen − p_ref (eq. 3.5).

    γ' = −e is the integral state and ρ ≈ de/dt the filtered derivative. Eq. 3.5 as printed adds
    +c_D ρ, which feeds the error's growth back (negative damping); the ``thesis`` variant reproduces
    it by passing a negated ``c_d``, every other caller gets real damping.
    """
    return -c_p * ex + c_i * gamma_x - c_d * rho_x, -c_p * ey + c_i * gamma_y - c_d * rho_y


@njit(cache=True, inline="always", error_model="numpy")
def clamp_norm(x: float, y: float, limit: float) -> tuple[float, float]:
    """(x, y) scaled down to norm ``limit`` if longer; ``limit`` ≤ 0 means no clamp."""
    if limit <= 0.0:
        return x, y
    n = math.sqrt(x * x + y * y)
    if n > limit:
        return x * limit / n, y * limit / n
    return x, y


@njit(cache=True, inline="always", error_model="numpy")
def group_scale(vx: float, vy: float, gx: float, gy: float, max_speed: float) -> float:
    """Largest s in [0, 1] with ‖v + s·g‖ ≤ max_speed, for v = u^f + u^o and g = u^g.

    Scaling the group term alone before the actuator saturates keeps the formation and avoidance
    terms' authority: when the sum is clipped to the maximum speed as a whole, an error along the
    direction of travel cannot be corrected while the group term dominates. If v alone is already
    faster than ``max_speed`` the group term is dropped (s = 0).
    """
    if (vx + gx) ** 2 + (vy + gy) ** 2 <= max_speed * max_speed:
        return 1.0
    vv = vx * vx + vy * vy
    if vv >= max_speed * max_speed:
        return 0.0
    gg = gx * gx + gy * gy
    vg = vx * gx + vy * gy
    # ‖v + s g‖² = max²: gg s² + 2 vg s + (vv − max²) = 0, positive root
    return (-vg + math.sqrt(vg * vg - gg * (vv - max_speed * max_speed))) / gg


@njit(cache=True, inline="always", error_model="numpy")
def centroid_estimate(
    mode: int,
    px: float,
    py: float,
    dx: float,
    dy: float,
    qx: float,
    qy: float,
    cx: float,
    cy: float,
) -> tuple[float, float]:
    """Robot i's estimate of the group centroid.

    Args:
        mode: 0 coordinator (the thesis' central coordinator tells the true centroid (cx, cy)),
            1 local (own position plus the desired offset p*_cen − p*_i = (dx, dy)),
            2 consensus (x_i = p_i + q_i with q' = −k Σ_j w_ij (x_i − x_j), so mean(x) = mean(p)).
        px, py: own position (odometry).
        dx, dy: desired offset from p*_i to the desired centroid.
        qx, qy: consensus correction q_i.
        cx, cy: the coordinator's centroid (read in mode 0 only).
    """
    if mode == 0:
        return cx, cy
    if mode == 1:
        return px + dx, py + dy
    return px + qx, py + qy


@njit(cache=True, inline="always", error_model="numpy")
def body_gap(vx: float, vy: float, inflate: float, limit: float) -> tuple[bool, float, float]:
    """One row of :func:`body_gaps`: whether the vector (vx, vy) = p_i − q is kept (its gap
    ‖v‖ − ``inflate`` within ``limit``), and the vector shortened by ``inflate`` (floored at 1 µm)."""
    nrm = math.sqrt(vx * vx + vy * vy)
    gap = nrm - inflate
    if nrm > 1e-12 and gap <= limit:
        sc = max(gap, 1e-6) / nrm
        return True, vx * sc, vy * sc
    return False, 0.0, 0.0


@njit(cache=True, inline="always", error_model="numpy")
def body_gaps(vectors: np.ndarray, count: int, inflate: float, limit: float, out: np.ndarray) -> int:
    """Rows of ``vectors`` (p_i − q) whose gap ‖v‖ − ``inflate`` is within ``limit``, shortened by
    ``inflate`` (floored at 1 µm), written to ``out``; returns how many.

    Clearance is measured from the robot's body: for obstacle points ``inflate`` is the body
    radius, for another robot's centre it is two radii. The avoidance law then sees the body
    surface as if the robot were a point.
    """
    m = 0
    for k in range(count):
        kept, sx, sy = body_gap(vectors[k, 0], vectors[k, 1], inflate, limit)
        if kept:
            out[m, 0] = sx
            out[m, 1] = sy
            m += 1
    return m


@njit(cache=True, inline="always", error_model="numpy")
def combine_command(
    ufx: float,
    ufy: float,
    uax: float,
    uay: float,
    urx: float,
    ury: float,
    zx: float,
    zy: float,
    ex: float,
    ey: float,
    gx_: float,
    gy_: float,
    rx_: float,
    ry_: float,
    prm: np.ndarray,
) -> tuple[float, float]:
    """u_i = u^f + u^g + u^o (eq. 3.2) from the terms, each switchable (``T_*``).

    Args:
        ufx, ufy: formation term (eq. 3.3); uax, uay: obstacle avoidance input u_α (eq. 3.7);
        urx, ury: robot–robot avoidance; zx, zy: ζ_i (eq. 3.11: u^o = ζ_i, plus ``DIRECT``·u_α
        in the default variant); ex, ey: centroid error; gx_, gy_: γ_i; rx_, ry_: ρ_i.
    """
    if prm[P.T_DIFFUSION] > 0.5:
        uox = zx + prm[P.DIRECT] * uax
        uoy = zy + prm[P.DIRECT] * uay
    else:
        uox = uax
        uoy = uay
    ugx, ugy = group_term(ex, ey, gx_, gy_, rx_, ry_, prm[P.C_P], prm[P.C_I], prm[P.C_D])
    vx = prm[P.T_FORMATION] * ufx + prm[P.T_AVOID] * (uox + urx)
    vy = prm[P.T_FORMATION] * ufy + prm[P.T_AVOID] * (uoy + ury)
    gx = prm[P.T_GROUP] * ugx
    gy = prm[P.T_GROUP] * ugy
    gs = 1.0
    if prm[P.GROUP_PRIORITY] > 0.5 and prm[P.ACT_ENABLED] > 0.5:
        gs = group_scale(vx, vy, gx, gy, prm[P.MAX_SPEED])
    return vx + gs * gx, vy + gs * gy

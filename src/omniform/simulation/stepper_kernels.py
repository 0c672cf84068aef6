"""Batched numba pieces of the stepped engine: ideal observation, the reactive controller, the
kinematic plant. Each loops over episodes in parallel and skips finished ones (``active`` False).

They call the same per-robot functions as the fused kernel (:mod:`omniform.control.reactive`,
:mod:`omniform.models.actuator`), so ideal sensing + reactive control + the kinematic plant give the
fused kernel's results.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from omniform.control import params as P  # noqa: N812
from omniform.control.reactive import advance_state, centroid_estimate, consensus_gradient, reactive_command
from omniform.control.reference import advance_reference, path_point
from omniform.models.actuator import actuate


@njit(cache=True, parallel=True, error_model="numpy")
def ideal_observation(
    p: np.ndarray,
    cp: np.ndarray,
    pair: np.ndarray,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    active: np.ndarray,
    rel: np.ndarray,
    rel_valid: np.ndarray,
    away: np.ndarray,
    away_count: np.ndarray,
    robots: np.ndarray,
    robots_count: np.ndarray,
) -> None:
    """Exact local observations from ground truth.

    Args:
        p: (B, N, 2) positions; cp: (B, N, K, 3) closest obstacle points; pair: (B, N, N) distances.
        nbr, nbr_cnt: neighbour table; active: (B,) bool.
        rel (B, N, Kn, 2), rel_valid (B, N, Kn), away (B, N, K, 2), away_count (B, N),
        robots (B, N, N, 2), robots_count (B, N): outputs (see ``stepper.Observation``).
    """
    n = p.shape[1]
    n_obs = away.shape[2]
    for b in prange(p.shape[0]):
        if not active[b]:
            continue
        for i in range(n):
            for k in range(nbr_cnt[i]):
                j = nbr[i, k]
                rel[b, i, k, 0] = p[b, j, 0] - p[b, i, 0]
                rel[b, i, k, 1] = p[b, j, 1] - p[b, i, 1]
                rel_valid[b, i, k] = True
            for k in range(n_obs):
                away[b, i, k, 0] = p[b, i, 0] - cp[b, i, k, 0]
                away[b, i, k, 1] = p[b, i, 1] - cp[b, i, k, 1]
            away_count[b, i] = n_obs
            m = 0
            for j in range(n):
                if j != i:
                    robots[b, i, m, 0] = p[b, i, 0] - p[b, j, 0]
                    robots[b, i, m, 1] = p[b, i, 1] - p[b, j, 1]
                    m += 1
            robots_count[b, i] = m


@njit(cache=True, parallel=True, error_model="numpy")
def reactive_batch(
    first: bool,
    odom: np.ndarray,
    centroid: np.ndarray,
    rel: np.ndarray,
    rel_valid: np.ndarray,
    away: np.ndarray,
    away_count: np.ndarray,
    robots: np.ndarray,
    robots_count: np.ndarray,
    nbr: np.ndarray,
    nbr_w: np.ndarray,
    nbr_cnt: np.ndarray,
    desired_rel: np.ndarray,
    dofs: np.ndarray,
    ref_path: np.ndarray,
    ref_cum: np.ndarray,
    prm: np.ndarray,
    active: np.ndarray,
    zeta: np.ndarray,
    gamma: np.ndarray,
    rho: np.ndarray,
    e_prev: np.ndarray,
    q: np.ndarray,
    ref_s: np.ndarray,
    c_f: np.ndarray,
    u: np.ndarray,
) -> None:
    """The reactive law for every robot of every running episode, then its state step.

    Args:
        first: True on the first control step.
        odom: (B, N, 2) each robot's own position (odometry).
        centroid: (B, 2) the coordinator's centroid (read only with ``centroid: coordinator``).
        rel ... robots_count: the observation (``stepper.Observation``).
        nbr, nbr_w, nbr_cnt, desired_rel: graph and desired shape; dofs: (N, 2) p*_cen − p*_i.
        ref_path, ref_cum: the centroid reference; prm: parameters; active: (B,) bool.
        zeta, gamma, rho, e_prev, q: (B, N, 2) controller states, ref_s: (B, N), updated in place.
        c_f: (N,) each robot's formation gain.
        u: (B, N, 2) output commands.
    """
    n = odom.shape[1]
    kmax = nbr.shape[1]
    mode = int(prm[P.CENTROID])
    k_cons = prm[P.K_CONSENSUS]
    dt = prm[P.DT]
    total = ref_cum[ref_cum.shape[0] - 1]
    for b in prange(odom.shape[0]):
        if not active[b]:
            continue
        w = np.zeros(max(kmax, 1))
        znb = np.zeros((max(kmax, 1), 2))
        scratch = np.zeros((max(away.shape[2], robots.shape[2], 1), 2))
        est = np.zeros((n, 2))
        dz = np.zeros((n, 2))
        e = np.zeros((n, 2))
        for i in range(n):
            est[i, 0], est[i, 1] = centroid_estimate(
                mode, odom[b, i, 0], odom[b, i, 1], dofs[i, 0], dofs[i, 1], q[b, i, 0], q[b, i, 1],
                centroid[b, 0], centroid[b, 1],
            )
        for i in range(n):
            cnt = nbr_cnt[i]
            for k in range(cnt):
                j = nbr[i, k]
                w[k] = nbr_w[i, k] if rel_valid[b, i, k] else 0.0
                znb[k, 0] = zeta[b, j, 0]
                znb[k, 1] = zeta[b, j, 1]
            rx, ry = path_point(ref_path, ref_cum, ref_s[b, i])
            e[i, 0] = est[i, 0] - rx
            e[i, 1] = est[i, 1] - ry
            u[b, i, 0], u[b, i, 1], dz[i, 0], dz[i, 1] = reactive_command(
                rel[b, i], desired_rel[i], w, cnt, c_f[i], away[b, i], away_count[b, i], robots[b, i],
                robots_count[b, i], zeta[b, i], znb, gamma[b, i], rho[b, i], e[i, 0], e[i, 1], scratch, prm,
            )
        for i in range(n):
            zeta[b, i, 0], zeta[b, i, 1], gamma[b, i, 0], gamma[b, i, 1], rho[b, i, 0], rho[b, i, 1] = (
                advance_state(
                    zeta[b, i, 0], zeta[b, i, 1], dz[i, 0], dz[i, 1], gamma[b, i, 0], gamma[b, i, 1],
                    rho[b, i, 0], rho[b, i, 1], e_prev[b, i, 0], e_prev[b, i, 1], e[i, 0], e[i, 1], first,
                    prm,
                )
            )
            e_prev[b, i, 0] = e[i, 0]
            e_prev[b, i, 1] = e[i, 1]
            ref_s[b, i] = advance_reference(ref_s[b, i], e[i, 0], e[i, 1], total, prm)
        if mode == 2:
            # q' = −k Σ_j w_ij (x_i − x_j) with the neighbours' broadcast estimates x_j
            for i in range(n):
                dz[i, 0], dz[i, 1] = consensus_gradient(i, est, nbr, nbr_w, nbr_cnt)
            for i in range(n):
                q[b, i, 0] -= k_cons * dz[i, 0] * dt
                q[b, i, 1] -= k_cons * dz[i, 1] * dt


@njit(cache=True, parallel=True, error_model="numpy")
def kinematic_step(
    u: np.ndarray,
    omega: np.ndarray,
    v: np.ndarray,
    p: np.ndarray,
    yaw: np.ndarray,
    active: np.ndarray,
    prm: np.ndarray,
) -> None:
    """Actuator model (velocity profile, eq. of thesis §4.2.2) and explicit Euler, in place.

    Args:
        u: (B, N, 2) commands; omega: (B, N) yaw-rate commands (rad/s, not shaped).
        v: (B, N, 2) applied velocities; p: (B, N, 2) positions; yaw: (B, N), updated.
        active: (B,) bool.
    """
    dt = prm[P.DT]
    act_on = prm[P.ACT_ENABLED] > 0.5
    for b in prange(p.shape[0]):
        if not active[b]:
            continue
        for i in range(p.shape[1]):
            v[b, i, 0], v[b, i, 1] = actuate(
                u[b, i, 0], u[b, i, 1], v[b, i, 0], v[b, i, 1], dt, act_on, prm[P.DEADZONE], prm[P.MIN_SPEED],
                prm[P.MAX_SPEED], prm[P.MAX_ACCEL], prm[P.S_WIDTH],
            )
            p[b, i, 0] += v[b, i, 0] * dt
            p[b, i, 1] += v[b, i, 1] * dt
            a = yaw[b, i] + omega[b, i] * dt
            yaw[b, i] = (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, error_model="numpy")
def centroids(p: np.ndarray, out: np.ndarray) -> None:
    """(B, 2) mean of each episode's (N, 2) positions, summed in the fused kernel's order."""
    n = p.shape[1]
    for b in range(p.shape[0]):
        cx = 0.0
        cy = 0.0
        for i in range(n):
            cx += p[b, i, 0] / n
            cy += p[b, i, 1] / n
        out[b, 0] = cx
        out[b, 1] = cy

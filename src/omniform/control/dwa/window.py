"""The dynamic window (thesis §3.2.1): the velocity samples one DWA decision may choose from.

Samples (v_x, v_y, ω) form an n_vx × n_vy × n_ω lattice; v is in the frame of a virtual centroid
heading θ (which ω turns, so rollouts curve). Translational samples lie in the disc of radius
a_max·T around the current velocity (T = decision period) and in the speed disc ‖v‖ ≤ v_max; ω in
[ω₀ − α_max T, ω₀ + α_max T] ∩ [−ω_max, ω_max]. The current velocity and, when reachable, the stop
sample are added.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control.dwa.params import A_MAX, ALPHA_MAX, N_VX, N_VY, N_W, PERIOD, V_MAX, W_MAX


@njit(cache=True, nogil=True, error_model="numpy")
def make_samples(theta: float, vx0: float, vy0: float, w0: float, prm: np.ndarray) -> np.ndarray:
    """(S, 3) samples (v_x, v_y, ω) of the dynamic window, v in the virtual frame of heading θ.

    Args:
        theta: virtual centroid heading (rad).
        vx0, vy0: current (previous) DWA velocity in the world frame (m/s).
        w0: current ω (rad/s).
        prm: DWA parameter vector (:mod:`omniform.control.dwa.params`).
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

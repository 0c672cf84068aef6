"""The Nexus velocity profile (thesis §4.2.2, Fig. 4.3) applied to a commanded velocity vector.

Speed s = ‖u‖ is shaped and the direction of u is kept:

* s < deadzone → 0 (no jitter);
* above the deadzone, at least ``min_speed``: a logistic S-curve of width w = ``s_curve_width``
  centred at deadzone + 4w lifts small commands from ≈ 0 at the deadzone (1.8 % of ``min_speed``)
  to ``min_speed`` (98 % of it at deadzone + 8w); commands above ``min_speed`` pass unchanged;
* at most ``max_speed``;
* the applied velocity vector changes by at most ``max_accel·dt`` per step (``max_accel`` = inf:
  no limit over time, the shaped command is applied at once — the thesis' numerical example).

With the profile switched off the command is applied as it is (p' = u).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def shaped_speed(s: float, deadzone: float, min_speed: float, max_speed: float, width: float) -> float:
    """Speed after deadzone, S-curve and saturation, for a commanded speed s ≥ 0 (m/s)."""
    if s < deadzone:
        return 0.0
    if s >= min_speed:
        return min(s, max_speed)  # the S-curve is below min_speed ≤ s here
    centre = deadzone + 4.0 * width
    lifted = min_speed / (1.0 + math.exp(-(s - centre) / width))
    return min(max(s, lifted), max_speed)


@njit(cache=True, inline="always", error_model="numpy")
def actuate(
    ux: float,
    uy: float,
    vx: float,
    vy: float,
    dt: float,
    enabled: bool,
    deadzone: float,
    min_speed: float,
    max_speed: float,
    max_accel: float,
    width: float,
) -> tuple[float, float]:
    """Velocity applied this step given command u and the previous applied velocity v (m/s).

    ``max_accel`` (m/s²) may be inf (no rate limit); then ``lim`` is inf and no step is scaled.
    """
    if not enabled:
        return ux, uy
    s = math.sqrt(ux * ux + uy * uy)
    tx = 0.0
    ty = 0.0
    if s > 0.0:
        shaped = shaped_speed(s, deadzone, min_speed, max_speed, width)
        if shaped == s:  # k = s / s = 1 exactly: the command passes unchanged (one division less)
            tx = ux
            ty = uy
        else:
            k = shaped / s
            tx = ux * k
            ty = uy * k
    dx = tx - vx
    dy = ty - vy
    lim = max_accel * dt
    if lim < math.inf:  # no rate limit (inf): no step is scaled, and its norm is not needed
        dv = math.sqrt(dx * dx + dy * dy)
        if dv > lim:
            dx *= lim / dv
            dy *= lim / dv
    return vx + dx, vy + dy


def velocity_profile(
    speeds: np.ndarray,
    deadzone: float = 0.03,
    min_speed: float = 0.1,
    max_speed: float = 0.7,
    width: float = 0.0025,
) -> np.ndarray:
    """Vectorized :func:`shaped_speed` for plotting Fig. 4.3 and testing; speeds any shape (m/s)."""
    s = np.asarray(speeds, dtype=np.float64)
    centre = deadzone + 4.0 * width
    lifted = min_speed / (1.0 + np.exp(-(s - centre) / width))
    return np.where(s < deadzone, 0.0, np.minimum(np.maximum(s, lifted), max_speed))

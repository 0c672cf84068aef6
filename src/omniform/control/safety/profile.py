"""The velocity a command drives under the Nexus profile, and the command that drives a velocity.

The filter decides the velocity u* the robot is to drive over the next period; the actuator
profile (thesis §4.2.2, :func:`omniform.models.actuator.actuate`) stands between the command and
that velocity: it brakes toward 0 below the deadzone, lifts commands between the deadzone and
``min_speed`` along a steep S-curve, and moves the velocity by at most a·T per period toward the
shaped command. Its shaped speed is continuous and increasing from the deadzone on, so every
speed of [deadzone, V] is the shaped speed of exactly one command speed (:func:`command_for`
inverts it); speeds in (0, deadzone) are no command's, the robot only passes through them while
accelerating or braking. :func:`realise` picks the command for u*.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import AX, AY, BETA, SOFT
from omniform.models.actuator import actuate

#: a driven velocity counts as keeping a barrier row within this (m/s)
KEEP_TOL = 1e-9
#: :func:`violation`'s offset for a velocity that breaks a barrier other than an approaching
#: obstacle's (m/s; above any closing speed a barrier can see)
STATIC_BROKEN = 1.0e3


@njit(cache=True, inline="always", error_model="numpy")
def driven(x: float, y: float, vx: float, vy: float, prm: np.ndarray) -> tuple[float, float]:
    """The velocity (m/s) the robot drives one period after command (x, y) from velocity v."""
    return actuate(
        x, y, vx, vy, prm[S.PERIOD], prm[S.PROFILE] > 0.5, prm[S.DEADZONE], prm[S.MIN_SPEED], prm[S.V_MAX],
        prm[S.A_MAX], prm[S.S_WIDTH],
    )


@njit(cache=True, inline="always", error_model="numpy")
def command_for(x: float, y: float, prm: np.ndarray) -> tuple[float, float]:
    """The command whose shaped speed is ‖(x, y)‖, same direction (m/s): the inverse of the
    profile's speed shaping. For a speed s in [deadzone, min_speed) that the S-curve
    L(c) = min_speed / (1 + exp(−(c − deadzone − 4w)/w)) lifts (L(s) > s) the command speed is
    L⁻¹(s) = deadzone + 4w − w·ln(min_speed/s − 1); every other speed is its own command. A speed
    below the deadzone has no command: 0 is returned (brake)."""
    s = math.sqrt(x * x + y * y)
    if prm[S.PROFILE] < 0.5 or s >= prm[S.MIN_SPEED]:
        return x, y
    if s < prm[S.DEADZONE]:
        return 0.0, 0.0
    w = prm[S.S_WIDTH]
    centre = prm[S.DEADZONE] + 4.0 * w
    if prm[S.MIN_SPEED] / (1.0 + math.exp(-(s - centre) / w)) <= s:
        return x, y
    c = centre - w * math.log(prm[S.MIN_SPEED] / s - 1.0)
    return x * c / s, y * c / s


@njit(cache=True, inline="always", error_model="numpy")
def violation(rows: np.ndarray, nb: int, x: float, y: float) -> tuple[float, int]:
    """How far (x, y) breaks the first nb barrier rows, ranked, and the row it breaks most.

    The rows that give way first (``barrier.SOFT``: approaching obstacles, a payload's edges) rank
    below the rest, as in ``filter.least_violation``: while (x, y) keeps every other row (within
    ``KEEP_TOL``) the value is the largest a·x − β over all rows (m/s, > 0 where it closes faster
    than a barrier allows); where it breaks another row it is ``STATIC_BROKEN`` plus that row's
    a·x − β. The row is the one that sets the value; (−inf, −1) without rows."""
    worst = -math.inf
    row = -1
    fixed = -math.inf
    fixed_row = -1
    for k in range(nb):
        e = rows[k, AX] * x + rows[k, AY] * y - rows[k, BETA]
        if e > worst:
            worst = e
            row = k
        if rows[k, SOFT] < 0.5 and e > fixed:
            fixed = e
            fixed_row = k
    if fixed > KEEP_TOL:
        return STATIC_BROKEN + fixed, fixed_row
    return worst, row


@njit(cache=True, inline="always", error_model="numpy")
def full_step(ex: float, ey: float, vx: float, vy: float, prm: np.ndarray) -> tuple[float, float]:
    """The command that changes the velocity v by a full a·T along the direction (ex, ey) within
    one period (at most V): under the profile a command far along that direction (at least
    ``min_speed`` + ‖v‖ + a·T beyond v), which the profile drives as given and so approaches at
    the acceleration limit; without it v + a·T·e/‖e‖ itself. v for a zero direction."""
    e = math.sqrt(ex * ex + ey * ey)
    if e <= 0.0:
        return vx, vy
    reach = prm[S.A_MAX] * prm[S.PERIOD]
    if prm[S.PROFILE] > 0.5:
        reach += prm[S.MIN_SPEED] + math.sqrt(vx * vx + vy * vy)
    sx = vx + ex * reach / e
    sy = vy + ey * reach / e
    ss = math.sqrt(sx * sx + sy * sy)
    if ss > prm[S.V_MAX]:
        sx *= prm[S.V_MAX] / ss
        sy *= prm[S.V_MAX] / ss
    return sx, sy


@njit(cache=True, inline="always", error_model="numpy")
def first_choice(
    x: float, y: float, vx: float, vy: float, nominal: bool, prm: np.ndarray
) -> tuple[float, float]:
    """The command for velocity u* = (x, y): u* itself when it is the law's command unchanged
    (``nominal``, the filter stays transparent) or the profile is off; else :func:`command_for`,
    which drives u* exactly within a·T of v, or, for a u* in (0, deadzone), which no command
    drives, a full step toward it."""
    s = math.sqrt(x * x + y * y)
    if nominal or prm[S.PROFILE] < 0.5:
        return x, y
    if 0.0 < s < prm[S.DEADZONE]:
        return full_step(x - vx, y - vy, vx, vy, prm)
    return command_for(x, y, prm)


@njit(cache=True, inline="always", error_model="numpy")
def realise(
    x: float, y: float, vx: float, vy: float, nominal: bool, braking: bool, rows: np.ndarray, nb: int,
    prm: np.ndarray,
) -> tuple[float, float, float, float, bool]:
    """The command for the velocity u* = (x, y), from the measured velocity v (module docstring).

    The first choice is :func:`first_choice`. Where the velocity it drives breaks a barrier, the
    candidates are a full a·T step straight out of the most broken barrier (along its normal n),
    a full step toward u* and 0 (brake): of those whose driven velocity keeps every barrier the
    one nearest u* is taken, else the one that breaks them least. ``braking`` (no command meets
    every constraint and u* is the braking velocity) tries only the step out of the most broken
    barrier: braking does not help a robot that has stopped against an obstacle coming at it.

    Returns:
        (c_x, c_y, v'_x, v'_y, replaced): the command, the velocity it drives after one period
        (m/s), and whether a barrier made the filter replace the first choice.
    """
    cx, cy = first_choice(x, y, vx, vy, nominal, prm)
    dx, dy = driven(cx, cy, vx, vy, prm)
    worst, row = violation(rows, nb, dx, dy)
    # without the profile the robot drives u* itself, which the QP keeps within the limits; only
    # braking may have to give way to a step out of a barrier
    if worst <= KEEP_TOL or (prm[S.PROFILE] < 0.5 and not braking):
        return cx, cy, dx, dy, False
    bx, by, bdx, bdy = cx, cy, dx, dy
    best = math.inf  # squared distance to u* of the best candidate that keeps the barriers
    for j in range(1 if braking else 3):
        if j == 0:
            kx, ky = full_step(-rows[row, AX], -rows[row, AY], vx, vy, prm)
        elif j == 1:
            kx, ky = full_step(x - vx, y - vy, vx, vy, prm)
        else:
            kx, ky = 0.0, 0.0  # the profile brakes at its limit
        fx, fy = driven(kx, ky, vx, vy, prm)
        w, _ = violation(rows, nb, fx, fy)
        gap = (fx - x) ** 2 + (fy - y) ** 2
        if w <= KEEP_TOL and gap < best:
            bx, by, bdx, bdy, best = kx, ky, fx, fy, gap
        elif best == math.inf and w < worst - KEEP_TOL:
            bx, by, bdx, bdy, worst = kx, ky, fx, fy, w
    return bx, by, bdx, bdy, not (bx == cx and by == cy)

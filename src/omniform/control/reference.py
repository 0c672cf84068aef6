"""The centroid reference: a goal point or waypoints, and how each robot's reference moves along them.

The reference is a polyline (W, 2) with cumulative arc lengths (W,); with two more columns (W, 4)
it also carries the formation's scale σ and rotation θ (rad) at each vertex (``planning.squeeze``:
a formation that squeezes through an opening narrower than itself), read by :func:`path_shape`.
Each robot keeps its own arc length s_i (local state): it advances at ``goal.speed`` while the
robot's centroid estimate is within the look-ahead distance of the point at s_i, so the group term
pulls along the waypoints without running away from a formation that is held up by an obstacle.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control import params as P  # noqa: N812


def cumulative_length(path: np.ndarray) -> np.ndarray:
    """(W,) arc length at each vertex of the polyline ``path`` (W, 2); zeros(1) for a single point."""
    a = np.asarray(path, dtype=np.float64)
    p = a[:, :2] if a.ndim == 2 else a.reshape(-1, 2)
    if len(p) == 1:
        return np.zeros(1)
    return np.concatenate([[0.0], np.cumsum(np.sqrt(np.sum(np.diff(p, axis=0) ** 2, axis=1)))])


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


@njit(cache=True, inline="always", error_model="numpy")
def advance_reference(s: float, ex: float, ey: float, total: float, prm: np.ndarray) -> float:
    """A robot's reference arc length after one step.

    Args:
        s: current arc length (m).
        ex, ey: the robot's centroid estimate minus the reference point at s.
        total: the reference path's length (m).
    """
    if s < total and ex * ex + ey * ey < prm[P.LOOKAHEAD] ** 2:
        return min(total, s + prm[P.REF_SPEED] * prm[P.DT])
    return s


@njit(cache=True, inline="always", error_model="numpy")
def path_shape(path: np.ndarray, cum: np.ndarray, s: float) -> tuple[float, float]:
    """The formation transform at arc length s: (a, b) = σ (cos θ, sin θ), the scale σ and rotation
    θ of ``path``'s columns 2 and 3 interpolated linearly in s (``planning.squeeze``); (1, 0), the
    formation as designed, for a path of two columns. The desired offsets of the formation become
    A p* with A = [[a, −b], [b, a]]."""
    w = path.shape[0]
    if path.shape[1] < 4:
        return 1.0, 0.0
    if w == 1 or s <= 0.0:
        k = 0
        f = 0.0
    elif s >= cum[w - 1]:
        k = w - 2
        f = 1.0
    else:
        k = 0
        while k < w - 2 and cum[k + 1] < s:
            k += 1
        seg = cum[k + 1] - cum[k]
        f = (s - cum[k]) / seg if seg > 0.0 else 0.0
    if w == 1:
        sig = path[0, 2]
        th = path[0, 3]
    else:
        sig = path[k, 2] + f * (path[k + 1, 2] - path[k, 2])
        th = path[k, 3] + f * (path[k + 1, 3] - path[k, 3])
    return sig * math.cos(th), sig * math.sin(th)


@njit(cache=True, inline="always", error_model="numpy")
def shaped(a: float, b: float, x: float, y: float) -> tuple[float, float]:
    """A (x, y) for the transform A = [[a, −b], [b, a]] of :func:`path_shape`."""
    return a * x - b * y, b * x + a * y


def squeezes(path: np.ndarray) -> bool:
    """Whether the reference ``path`` (W, 2 or 4) ever asks the formation for another scale or
    rotation than the designed one (``planning.squeeze``)."""
    a = np.asarray(path)
    return bool(a.ndim == 2 and a.shape[1] >= 4 and (np.any(a[:, 2] != 1.0) or np.any(a[:, 3] != 0.0)))

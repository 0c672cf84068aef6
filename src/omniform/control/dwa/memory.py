"""Each robot's obstacle memory: a ring of its last decisions' obstacle observations (thesis Fig. 4.2).

A robot keeps the obstacle points it sensed at its last F decisions — F = 1 + obstacle_memory /
period — as world points placed by its own odometry, with the normal toward the robot at the time
and the predicted approach of each point (a moving obstacle), so that a teammate who hides an
obstacle for a moment does not erase it from the robot's costmap (:mod:`.costmap`).

:func:`remember` (compiled, per robot, called by the step at each decision) writes one frame; the
:class:`ObstacleMemory` arrays hold the ring of every robot, shaped (..., F, M, 2) with any leading
robot shape ((B, N) in the batch part, (1,) in the agent).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit


def memory_frames(cfg: Any) -> int:
    """F, the frames a robot remembers: the current one plus ``obstacle_memory`` / ``period``
    (``cfg`` is ``controller.dwa``)."""
    return 1 + int(float(cfg.obstacle_memory) / float(cfg.period) + 1e-9)


class ObstacleMemory:
    """Every robot's ring of remembered observations.

    Args:
        shape: the leading robot shape, e.g. (B, N) or (1,).
        frames: F (:func:`memory_frames`).

    Attributes:
        q: (..., F, M, 2) points (world, m); normal: (..., F, M, 2) their vectors p_i − q toward the
            robot; shift: (..., F, M) predicted approach (m); count: (..., F) valid rows per frame.
            M grows with the widest observation seen (:meth:`fit`).
    """

    def __init__(self, shape: tuple[int, ...], frames: int) -> None:
        self.q = np.zeros((*shape, frames, 1, 2))
        self.normal = np.zeros((*shape, frames, 1, 2))
        self.shift = np.zeros((*shape, frames, 1))
        self.count = np.zeros((*shape, frames), dtype=np.int64)

    def fit(self, m: int) -> None:
        """Make room for observations of ``m`` points (rows beyond a frame's count are never read)."""
        grow = m - self.q.shape[-2]
        if grow <= 0:
            return
        lead = [(0, 0)] * (self.q.ndim - 2)
        self.q = np.pad(self.q, [*lead, (0, grow), (0, 0)])
        self.normal = np.pad(self.normal, [*lead, (0, grow), (0, 0)])
        self.shift = np.pad(self.shift, [*lead, (0, grow)])


@njit(cache=True, nogil=True, error_model="numpy")
def remember(
    frame: int, px: float, py: float, away: np.ndarray, cnt: int, q: np.ndarray, normal: np.ndarray,
    shift: np.ndarray, count: np.ndarray, tau: float, period: float, max_speed: float,
) -> None:
    """Store one robot's observation of this decision as frame ``frame`` of its ring.

    A point's approach speed is its displacement along its normal since the previous decision
    (matched to the nearest previous point, within 0.5 m): the closest point of a static convex
    obstacle only slides along the boundary, a moving obstacle's comes toward (or away from) the
    robot. Below 0.05 m/s it is sliding along a static boundary, or noise.

    Args:
        frame: the number of decisions stored before (the ring slot is frame mod F).
        px, py: own odometry (m); away: (M, 2) p_i − q of the sensed points, ``cnt`` valid rows.
        q, normal: (F, M', 2), shift: (F, M'), count: (F,): the robot's ring, M' ≥ cnt, in place.
        tau: ``obstacle_prediction`` (s), 0 = static; period: decision period (s); max_speed: cap
            of a point's approach speed (m/s).
    """
    frames = q.shape[0]
    f = frame % frames
    prev = (frame - 1) % frames
    # with one frame the slot written is the one read: every shift first, then the points
    for j in range(cnt):
        sh = 0.0
        if tau > 0 and frame != 0:
            qx = px - away[j, 0]
            qy = py - away[j, 1]
            best = np.inf
            kb = 0
            for k in range(count[prev]):
                dx = qx - q[prev, k, 0]
                dy = qy - q[prev, k, 1]
                d = math.sqrt(dx * dx + dy * dy)
                if d < best:
                    best = d
                    kb = k
            if best < 0.5:
                ax = away[j, 0]
                ay = away[j, 1]
                nrm = max(math.sqrt(ax * ax + ay * ay), 1e-12)
                v_n = ((qx - q[prev, kb, 0]) * ax + (qy - q[prev, kb, 1]) * ay) / nrm / period
                if v_n > 0.05:
                    sh = min(v_n, max_speed) * tau
        shift[f, j] = sh
    for j in range(cnt):
        q[f, j, 0] = px - away[j, 0]
        q[f, j, 1] = py - away[j, 1]
        normal[f, j, 0] = away[j, 0]
        normal[f, j, 1] = away[j, 1]
    count[f] = cnt

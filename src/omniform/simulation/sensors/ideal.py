"""``sensing.mode: ideal``: exact local observations from ground truth — every graph neighbour,
every obstacle's closest boundary point, every other robot."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

from omniform.core.types import GroundTruth, Observation, Setup


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def ideal_observation(
    p: np.ndarray,
    cp: np.ndarray,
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
        p: (B, N, 2) positions; cp: (B, N, K, 3) closest obstacle points.
        nbr, nbr_cnt: neighbour table; active: (B,) bool.
        rel (B, N, Kn, 2), rel_valid (B, N, Kn), away (B, N, K, 2), away_count (B, N),
        robots (B, N, N, 2), robots_count (B, N): outputs (see ``core.types.Observation``).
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


class IdealSensing:
    """The ``ideal`` sensing part (``core.parts.Sensing``)."""

    def __init__(self, setup: Setup):
        c = setup.compiled
        b, n = setup.episodes, setup.robots
        self.compiled = c
        self.obs = Observation.empty(b, n, c.nbr.shape[1], c.world.n_obstacles, n - 1)

    def observe(self, truth: GroundTruth) -> Observation:
        c = self.compiled
        o = self.obs
        ideal_observation(
            truth.position, truth.closest, c.nbr, c.nbr_cnt, truth.active,
            o.rel, o.rel_valid, o.away, o.away_count, o.robots, o.robots_count,
        )
        if c.world.n_obstacles == 0:
            o.away_count[:] = 0
        return o

    def episode_extras(self, b: int) -> dict[str, Any]:
        return {}

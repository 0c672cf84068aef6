"""Where the start prior sits in the scan: the robot's own placement error, taken out before a
teammate never seen is looked for near its start prediction (compiled).

The start prior predicts teammate j at p*_j − p*_i (the nominal start offsets, in the robot's frame),
but robot i itself was put down off its nominal place by some δ_i, so every prediction is off by
−δ_i at once. With formation spacings near the placement error (a 4 × 4 grid at 0.9 m, start noise
SD 0.2 m) the gated assignment then takes the neighbouring robot for every teammate of a robot
placed more than half a spacing off, and the formation converges to a wrong shape: 5 of 10
episodes failed in an empty world. The shift common to all predictions is estimated and removed:

* once teammates are tracked: the mean of (estimate − prior) over the tracks seen so far;
* before any: the shift within ± ``acquire_gate``/2 (searched on a 5 cm grid, the smallest norm on a
  tie) that brings most predictions next to a candidate cluster — the sum over the predictions of
  min(distance to the nearest candidate, :data:`TRUNCATE`)².

Half the gate keeps the search from jumping a whole spacing in a regular formation (where a
shifted constellation can fit as well, but for its edge).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["prior_shift"]

#: a prediction this far (m) or farther from every candidate counts the same (an occluded teammate)
TRUNCATE = 0.3
#: the shift grid's step (m)
STEP = 0.05


@njit(cache=True, nogil=True, error_model="numpy")
def _fit_cost(prior: np.ndarray, use: np.ndarray, centres: np.ndarray, sx: float, sy: float) -> float:
    """Σ over the predictions in ``use`` of min(distance of prior + (sx, sy) to a centre, TRUNCATE)²."""
    total = 0.0
    for t in range(prior.shape[0]):
        if not use[t]:
            continue
        best = TRUNCATE
        for c in range(centres.shape[0]):
            best = min(best, math.hypot(prior[t, 0] + sx - centres[c, 0], prior[t, 1] + sy - centres[c, 1]))
        total += best * best
    return total


@njit(cache=True, nogil=True, error_model="numpy")
def prior_shift(
    prior: np.ndarray, unseen: np.ndarray, seen: np.ndarray, current: np.ndarray, centres: np.ndarray,
    radius: float,
) -> tuple[float, float]:
    """The shift (m, robot frame) to add to the start predictions ``prior`` (T, 2) (module docstring).

    Args:
        prior: (T, 2) the start predictions in the robot's current frame.
        unseen: (T,) the tracks never seen, to be looked for near their prediction.
        seen: (T,) the tracks seen before; current: (T, 2) their estimates now (same frame).
        centres: (C, 2) this scan's candidate clusters; radius: the largest shift (m), > 0.
    """
    n = 0
    mx = 0.0
    my = 0.0
    for t in range(prior.shape[0]):
        if seen[t]:
            mx += current[t, 0] - prior[t, 0]
            my += current[t, 1] - prior[t, 1]
            n += 1
    if n > 0:
        mx /= n
        my /= n
        norm = math.hypot(mx, my)
        if norm > radius:
            mx *= radius / norm
            my *= radius / norm
        return mx, my
    if centres.shape[0] == 0 or not unseen.any():
        return 0.0, 0.0
    k = int(radius / STEP)
    bx = 0.0
    by = 0.0
    best = _fit_cost(prior, unseen, centres, 0.0, 0.0)
    best_norm = 0.0
    for a in range(-k, k + 1):
        for b in range(-k, k + 1):
            sx = a * STEP
            sy = b * STEP
            norm = math.hypot(sx, sy)
            if norm > radius:
                continue
            cost = _fit_cost(prior, unseen, centres, sx, sy)
            if cost < best - 1e-12 or (abs(cost - best) <= 1e-12 and norm < best_norm):
                best = cost
                best_norm = norm
                bx = sx
                by = sy
    return bx, by

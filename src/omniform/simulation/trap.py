"""The ``trapped`` failure's test of one state: a formation split around an obstacle (issue 18).

The thesis law's typical failure (thesis §5.1 "the centroid passes over an obstacle", §6.1 "can get
stuck"): the formation ends with one robot on each side of an obstacle's safe disc, the sideways
pushes on the two cancel, and ζ and γ wind up for the rest of the run. :func:`split_around_obstacle`
tests one state; :func:`omniform.simulation.scoring.score_finish` names an episode ``trapped`` from
how many of its last steps were split. Units: metres.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.control import params as P  # noqa: N812
from omniform.world.geometry import segment_obstacle_distance

#: An episode that did not reach the goal is ``trapped`` (not ``timeout``/``stalled``) only if its
#: centroid made no progress for at least this long before it ended (s; or ``success.stall_time``
#: if shorter): a formation that is only passing an obstacle when the horizon cuts it off still moves
TRAP_STILL = 20.0
#: ... and in at least this share of the steps since its last progress two robots were within
#: ``TRAP_REACH`` safe distances (``controller.safe_distance``) of one obstacle's boundary, on
#: opposite sides of it (:func:`split_around_obstacle`). A share, not the last state: at a 10 ms step
#: the thesis law's trap is a limit cycle that swings the robots out of that band now and then
#: (0.8–0.99 of the steps of a trapped episode are split at 10 ms, all of them at 1 ms)
TRAP_SHARE = 0.5
TRAP_REACH = 2.5
#: cos of the largest angle between an obstacle's push on a robot and the direction away from the
#: other robot of the pair (60°): the trap's pushes point apart (cos 0.8 in the thesis' example)
TRAP_APART = 0.5


@njit(cache=True, inline="always", error_model="numpy")
def _pushed_apart(p: np.ndarray, cp: np.ndarray, i: int, j: int, k: int) -> bool:
    """Whether obstacle k pushes robot i away from robot j: the direction from i's closest point of k
    to i makes an angle under 60° with p_i − p_j (cos > ``TRAP_APART``)."""
    ax = p[i, 0] - cp[i, k, 0]
    ay = p[i, 1] - cp[i, k, 1]
    dx = p[i, 0] - p[j, 0]
    dy = p[i, 1] - p[j, 1]
    den = math.sqrt((ax * ax + ay * ay) * (dx * dx + dy * dy))
    return den > 0.0 and ax * dx + ay * dy > TRAP_APART * den


@njit(cache=True, inline="always", error_model="numpy")
def split_pair(
    p: np.ndarray,
    cp: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    prm: np.ndarray,
) -> tuple[int, int, int]:
    """``(k, i, j)``: the obstacle a formation is split around and the two robots either side of it,
    or ``(-1, -1, -1)``. The first k with two robots i < j whose bodies are within ``TRAP_REACH``
    safe distances of it, each pushed by it away from the other (:func:`_pushed_apart`), and the
    segment between them through its safe disc (within R_safe of its boundary): one robot on each
    side, so the pushes across that segment cancel.

    Through the safe disc, not the obstacle itself: in the thesis' example the trap is a 2 m edge
    with both ends at R_safe from a circle of radius 0.75, and sqrt(1.25² − 1²) = 0.75 puts that
    edge exactly tangent to the obstacle. The push test keeps out two robots on the same side of
    a wall (pushed side by side, not apart) and robots inside a concave obstacle (pushed together).

    Args:
        p: (N, 2) positions; cp: (N, K, 3) their closest obstacle points and distances
            (``near.observe_world`` of the same state); kinds, circles, segs, seg_range: the
            world; off: (K, 2) the obstacles' displacements at that state; prm: parameter vector.
    """
    n = p.shape[0]
    r_safe = prm[P.R_SAFE]
    reach = TRAP_REACH * r_safe + prm[P.RADIUS]
    for k in range(kinds.shape[0]):
        for i in range(n):
            if cp[i, k, 2] > reach:
                continue
            for j in range(i + 1, n):
                if cp[j, k, 2] > reach:
                    continue
                if not (_pushed_apart(p, cp, i, j, k) and _pushed_apart(p, cp, j, i, k)):
                    continue
                gap = segment_obstacle_distance(
                    p[i, 0], p[i, 1], p[j, 0], p[j, 1], kinds[k], circles[k], segs, seg_range[k, 0],
                    seg_range[k, 1], off[k, 0], off[k, 1],
                )
                if gap < r_safe:
                    return k, i, j
    return -1, -1, -1


@njit(cache=True, inline="always", error_model="numpy")
def split_around_obstacle(
    p: np.ndarray,
    cp: np.ndarray,
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    off: np.ndarray,
    prm: np.ndarray,
) -> int:
    """The obstacle a formation is split around (:func:`split_pair`), or −1."""
    return split_pair(p, cp, kinds, circles, segs, seg_range, off, prm)[0]

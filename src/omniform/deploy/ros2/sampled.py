"""Sampled-data helpers of the ROS 2 agent: the formation gain bound for a scan-rate control loop
and the graph diameter that caps the halt levels (:mod:`omniform.deploy.ros2.core`)."""

from __future__ import annotations

import numpy as np

__all__ = ["formation_gain", "graph_diameter"]


def graph_diameter(nbr: np.ndarray, cnt: np.ndarray) -> int:
    """Longest shortest path (hops) of the graph given as a neighbour table (breadth-first search)."""
    n = len(cnt)
    best = 0
    for src in range(n):
        dist = {src: 0}
        frontier = [src]
        while frontier:
            nxt = []
            for a in frontier:
                for b in nbr[a, : cnt[a]]:
                    if int(b) not in dist:
                        dist[int(b)] = dist[a] + 1
                        nxt.append(int(b))
            frontier = nxt
        best = max(best, max(dist.values()))
    return best


def formation_gain(c_f: float, period: float, degree: float, kappa: float) -> float:
    """The formation gain used at a control period T: min(c_f, κ / (2 T d_i)).

    The formation term held for T seconds is the sampled consensus x_{k+1} = (I − T C L) x_k with
    C = diag(c_i) (eq. 3.4 with per-robot gains). By Gershgorin every eigenvalue of C L lies in
    [0, max_i 2 c_i d_i], so c_i ≤ κ / (2 T d_i) bounds T λ ≤ κ: κ < 2 is stable, κ ≤ 1 does not
    overshoot. Each robot computes its bound from its own degree d_i = Σ_j w_ij (local information).
    With c_f = 10, T = 1/5.5 s and d_i = 2 the thesis gain gives T λ up to 7.3 (divergent); the bound
    is 1.375 /s. ``kappa`` 0 disables the limit.
    """
    if kappa <= 0 or degree <= 0 or period <= 0:
        return c_f
    return min(c_f, kappa / (2.0 * period * degree))

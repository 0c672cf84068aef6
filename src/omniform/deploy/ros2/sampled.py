"""The graph diameter that caps the ROS 2 agent's halt levels (:mod:`omniform.deploy.ros2.core`)."""

from __future__ import annotations

import numpy as np

__all__ = ["graph_diameter"]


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

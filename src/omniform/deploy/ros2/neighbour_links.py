"""What one agent hears from its graph neighbours: ζ_j with its halt level, the DWA velocity, the
centroid estimate, and when each neighbour was last heard (the ``neighbour_lost`` watchdog)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["NeighbourLinks"]


class NeighbourLinks:
    """Row k of every array is graph neighbour ``neighbours[k]``.

    Attributes:
        zeta: (K, 2) the neighbours' last broadcast ζ_j; halt: (K,) their halt levels (0: moving).
        centroid: (K, 2) their centroid estimates (``consensus``; NaN: none yet).
        v_dwa: (K, 2) their DWA velocities (world frame, m/s; DWA only).
        heard: (K,) last time each one's ζ arrived (s); ever: (K,) whether it ever did.
    """

    def __init__(self, neighbours: list[int]):
        k = len(neighbours)
        self.neighbours = list(neighbours)
        self.zeta = np.zeros((k, 2))
        self.halt = np.zeros(k)
        self.centroid = np.full((k, 2), np.nan)
        self.v_dwa = np.zeros((k, 2))
        self.heard = np.full(k, -math.inf)
        self.ever = np.zeros(k, dtype=bool)

    def on_zeta(self, j: int, zx: float, zy: float, t: float, halt: float = 0.0) -> None:
        """Neighbour j's broadcast ζ_j, heard at time t, with its halt level."""
        k = self.neighbours.index(j)
        self.zeta[k] = (zx, zy)
        self.halt[k] = halt
        self.heard[k] = t
        self.ever[k] = True

    def on_dwa(self, j: int, vx: float, vy: float) -> None:
        """Neighbour j's DWA velocity v_j^dwa (non-finite values are ignored)."""
        if math.isfinite(vx) and math.isfinite(vy):
            self.v_dwa[self.neighbours.index(j)] = (vx, vy)

    def on_centroid(self, j: int, cx: float, cy: float) -> None:
        """Neighbour j's centroid estimate x_j."""
        self.centroid[self.neighbours.index(j)] = (cx, cy)

    def start(self, t: float) -> None:
        """The robot starts at t: a neighbour never heard is lost one timeout after it."""
        self.heard[~self.ever] = t

    def lost(self, t: float, timeout: float) -> list[int]:
        """The neighbours not heard for more than ``timeout`` s at time t."""
        return [j for j, h in zip(self.neighbours, self.heard, strict=True) if t - h > timeout]

    def halted(self, since: float = -math.inf) -> list[int]:
        """The neighbours that report a halt, in a message heard at ``since`` or later (s)."""
        rows = zip(self.neighbours, self.halt, self.heard, strict=True)
        return [j for j, h, t in rows if h > 0 and t >= since]

    def nearest_halt(self, since: float = -math.inf) -> int:
        """The least halt level a neighbour reports in a message heard at ``since`` or later (0:
        none halted)."""
        levels = [h for h, t in zip(self.halt, self.heard, strict=True) if h > 0 and t >= since]
        return int(min(levels)) if levels else 0

    def carried(self, neighbours: list[int], grace_until: float) -> NeighbourLinks:
        """The links to a new set of graph neighbours (after a rewiring): the rows of the
        neighbours that stay are kept; a new neighbour starts unheard, with ``grace_until`` (s) as
        its time last heard, so it counts as lost only ``neighbour_timeout`` after that."""
        out = NeighbourLinks(neighbours)
        for k, j in enumerate(neighbours):
            if j in self.neighbours:
                a = self.neighbours.index(j)
                out.zeta[k], out.halt[k], out.centroid[k] = self.zeta[a], self.halt[a], self.centroid[a]
                out.v_dwa[k], out.heard[k], out.ever[k] = self.v_dwa[a], self.heard[a], self.ever[a]
            else:
                out.heard[k] = grace_until
        return out

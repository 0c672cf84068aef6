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

    def halted(self) -> list[int]:
        """The neighbours that report a halt."""
        return [j for j, h in zip(self.neighbours, self.halt, strict=True) if h > 0]

    def nearest_halt(self) -> int:
        """The least halt level a neighbour reports (0: none halted)."""
        levels = [h for h in self.halt if h > 0]
        return int(min(levels)) if levels else 0

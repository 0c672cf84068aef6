"""What one robot of a learning environment observes: a flat float32 vector of what it senses.

Robot i's vector, for K graph-neighbour slots and k nearest obstacle points (world-aligned axes,
m and m/s; :class:`ObservationLayout` gives each field's slice):

============================  =========  ===================================================
field                         length     meaning
============================  =========  ===================================================
``neighbours``                2K         p_j − p_i of the neighbour in slot k (zeros: unused
                                         slot, or the neighbour not seen)
``neighbours_seen``           K          1 where the neighbour is seen, else 0
``zeta_neighbours``           2K         the neighbours' last broadcast ζ_j (eq. 3.9; zeros
                                         without a ζ law, see ``FormationCore``)
``obstacles``                 2k         p_i − q for the k sensed obstacle points q nearest
                                         to the robot, nearest first (zeros past the last)
``obstacles_seen``            k          1 for the rows of ``obstacles`` in use
``velocity``                  2          the robot's own velocity (odometry)
``goal``                      2          the robot's own place at the final goal minus its
                                         position: g + (p*_i − p*_cen) − p_i
============================  =========  ===================================================

The slots follow ``formation.graph.neighbour_table`` (robot i's neighbours in increasing index).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

FIELDS = (
    "neighbours",
    "neighbours_seen",
    "zeta_neighbours",
    "obstacles",
    "obstacles_seen",
    "velocity",
    "goal",
)


@dataclass(frozen=True)
class ObservationLayout:
    """Where each field sits in a robot's observation vector (see the module docstring).

    Attributes:
        slots: K, the neighbour slots; nearest: k, the obstacle points kept.
    """

    slots: int
    nearest: int

    def widths(self) -> dict[str, int]:
        """Field name → its length, in vector order."""
        k, m = self.slots, self.nearest
        return dict(zip(FIELDS, (2 * k, k, 2 * k, 2 * m, m, 2, 2), strict=True))

    @property
    def size(self) -> int:
        """Length F of a robot's vector."""
        return sum(self.widths().values())

    def slices(self) -> dict[str, slice]:
        """Field name → its slice of a robot's vector (``obs[..., layout.slices()["goal"]]``)."""
        out: dict[str, slice] = {}
        at = 0
        for name, w in self.widths().items():
            out[name] = slice(at, at + w)
            at += w
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(F,) lower and upper bounds: the masks are in [0, 1], everything else unbounded."""
        low = np.full(self.size, -np.inf, dtype=np.float32)
        high = np.full(self.size, np.inf, dtype=np.float32)
        for name in ("neighbours_seen", "obstacles_seen"):
            low[self.slices()[name]] = 0.0
            high[self.slices()[name]] = 1.0
        return low, high


@njit(cache=True, nogil=True, error_model="numpy")
def build_observations(
    rel: np.ndarray,
    rel_valid: np.ndarray,
    away: np.ndarray,
    away_count: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    zeta: np.ndarray,
    nbr: np.ndarray,
    nbr_cnt: np.ndarray,
    slot_goal: np.ndarray,
    nearest: int,
    active: np.ndarray,
    dist2: np.ndarray,
    out: np.ndarray,
) -> None:
    """Every running episode's robot vectors (layout of the module docstring), in place.

    Args:
        rel, rel_valid, away, away_count: the sensing part's observation (``core.types.Observation``),
            (B, N, K, 2), (B, N, K), (B, N, M, 2), (B, N).
        position, velocity: (B, N, 2) the robots' odometry.
        zeta: (B, N, 2) every robot's broadcast ζ (zeros without a ζ law).
        nbr, nbr_cnt: the neighbour table (N, K), (N,).
        slot_goal: (N, 2) each robot's place at the final goal, g + p*_i − p*_cen.
        nearest: k, obstacle points kept per robot.
        active: (B,) bool; an ended episode keeps its last vectors.
        dist2: (M,) work space.
        out: (B, N, F) float32 output.
    """
    n = out.shape[1]
    k_slots = rel.shape[2]
    o_seen = 2 * k_slots
    o_zeta = o_seen + k_slots
    o_obs = o_zeta + 2 * k_slots
    o_mask = o_obs + 2 * nearest
    o_vel = o_mask + nearest
    for b in range(out.shape[0]):
        if not active[b]:
            continue
        for i in range(n):
            o = out[b, i]
            o[:] = 0.0
            for k in range(nbr_cnt[i]):
                j = nbr[i, k]
                if rel_valid[b, i, k]:
                    o[2 * k] = rel[b, i, k, 0]
                    o[2 * k + 1] = rel[b, i, k, 1]
                    o[o_seen + k] = 1.0
                o[o_zeta + 2 * k] = zeta[b, j, 0]
                o[o_zeta + 2 * k + 1] = zeta[b, j, 1]
            m = away_count[b, i]
            for r in range(m):
                dist2[r] = away[b, i, r, 0] ** 2 + away[b, i, r, 1] ** 2
            # k smallest of m by repeated selection: k and m are small (a few obstacles or clusters)
            for slot in range(min(nearest, m)):
                best = 0
                for r in range(1, m):
                    if dist2[r] < dist2[best]:
                        best = r
                o[o_obs + 2 * slot] = away[b, i, best, 0]
                o[o_obs + 2 * slot + 1] = away[b, i, best, 1]
                o[o_mask + slot] = 1.0
                dist2[best] = np.inf
            o[o_vel] = velocity[b, i, 0]
            o[o_vel + 1] = velocity[b, i, 1]
            o[o_vel + 2] = slot_goal[i, 0] - position[b, i, 0]
            o[o_vel + 3] = slot_goal[i, 1] - position[b, i, 1]

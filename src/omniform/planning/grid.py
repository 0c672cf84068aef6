"""Occupancy grids of the world or of observed obstacle points, and their C-space (thesis §4.2.4).

Cell (r, c) covers x ∈ [x0 + c·res, x0 + (c+1)·res), y ∈ [y0 + r·res, y0 + (r+1)·res); its centre
is (x0 + (c + ½)·res, y0 + (r + ½)·res). Rows are y, columns x.

C-space of a translating disc footprint of radius ρ (Fig. 4.4: slide the footprint along the
obstacle boundary) is the obstacle set grown by ρ. A cell is *free* when its centre is farther
than ρ + res/√2 from every obstacle. The extra half diagonal makes grid paths safe between cell
centres: any point of a segment joining two free neighbouring centres (or of any segment that only
crosses free cells) lies within res/√2 of a free centre, so, the distance being 1-Lipschitz, its
clearance is at least ρ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omniform.planning.edt import distance_transform, extent_clearance, points_clearance
from omniform.world.geometry import signed_distances
from omniform.world.world import World


@dataclass(frozen=True)
class GridFrame:
    """Placement of an (H, W) grid in the world: lower-left corner (x0, y0) and cell size in m."""

    x0: float
    y0: float
    resolution: float
    shape: tuple[int, int]

    @classmethod
    def covering(cls, lo: np.ndarray, hi: np.ndarray, resolution: float) -> GridFrame:
        """The smallest grid of cell size ``resolution`` whose cells cover the box [lo, hi]."""
        w = max(1, math.ceil((float(hi[0]) - float(lo[0])) / resolution - 1e-9))
        h = max(1, math.ceil((float(hi[1]) - float(lo[1])) / resolution - 1e-9))
        return cls(float(lo[0]), float(lo[1]), float(resolution), (h, w))

    def centres(self) -> np.ndarray:
        """(H, W, 2) cell centres in m."""
        h, w = self.shape
        xs = self.x0 + (np.arange(w) + 0.5) * self.resolution
        ys = self.y0 + (np.arange(h) + 0.5) * self.resolution
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def centre(self, cell: tuple[int, int]) -> np.ndarray:
        """(2,) centre of cell (r, c) in m."""
        r, c = cell
        return np.array([self.x0 + (c + 0.5) * self.resolution, self.y0 + (r + 0.5) * self.resolution])

    def cell_of(self, point: np.ndarray) -> tuple[int, int]:
        """(r, c) of the cell containing ``point`` (may lie outside the grid)."""
        c = math.floor((float(point[0]) - self.x0) / self.resolution)
        r = math.floor((float(point[1]) - self.y0) / self.resolution)
        return r, c

    def contains(self, cell: tuple[int, int]) -> bool:
        r, c = cell
        return 0 <= r < self.shape[0] and 0 <= c < self.shape[1]


@dataclass(frozen=True)
class CSpace:
    """A planning map: which cells the footprint centre may occupy.

    Attributes:
        frame: grid placement.
        free: (H, W) bool, True where the footprint centre is safe.
        clearance: (H, W) distance from each cell centre to the nearest obstacle in m (inf if none).
        inflation: the footprint radius ρ the map was built for (m).
    """

    frame: GridFrame
    free: np.ndarray
    clearance: np.ndarray
    inflation: float


def world_bounds(
    world: World, points: np.ndarray, padding: float, offsets: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of ``points`` (P, 2) and every obstacle's extent, padded by ``padding`` m."""
    pts = [np.asarray(points, dtype=float).reshape(-1, 2)]
    off = np.zeros((world.n_obstacles, 2)) if offsets is None else offsets
    for k in range(world.n_obstacles):
        cx, cy, r = world.circles[k]
        if r > 0:
            pts.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]) + off[k])
        s0, s1 = world.seg_range[k]
        if s1 > s0:
            seg = world.segments[s0:s1]
            pts.append(np.concatenate([seg[:, 0:2], seg[:, 2:4]]) + off[k])
    allp = np.concatenate(pts)
    return allp.min(axis=0) - padding, allp.max(axis=0) + padding


def cspace_from_world(
    world: World,
    frame: GridFrame,
    inflation: float,
    static_only: bool = True,
    offsets: np.ndarray | None = None,
) -> CSpace:
    """C-space of the world's obstacles for a disc footprint of radius ``inflation`` (exact distances).

    Moving obstacles are left out with ``static_only`` (the local planner deals with them); their
    ``offsets`` (K, 2) place them otherwise.
    """
    keep = ~world.moving if static_only else np.ones(world.n_obstacles, dtype=bool)
    centres = frame.centres()
    if world.n_obstacles and keep.any():
        sd = signed_distances(world, centres, offsets)[..., keep]
        clear = np.maximum(sd.min(axis=-1), 0.0)
    else:
        clear = np.full(frame.shape, np.inf)
    free = clear > inflation + frame.resolution / math.sqrt(2.0)
    return CSpace(frame, free, clear, float(inflation))


def new_extents(frame: GridFrame) -> np.ndarray:
    """(4, H, W) the boxes of the points binned into each cell (:func:`add_points`): x_lo, y_lo,
    x_hi, y_hi in m; (inf, inf, −inf, −inf) for a cell that holds none."""
    ext = np.empty((4, *frame.shape))
    ext[:2] = np.inf
    ext[2:] = -np.inf
    return ext


def add_points(frame: GridFrame, points: np.ndarray, occupied: np.ndarray, extents: np.ndarray) -> bool:
    """Bin ``points`` (P, 2) into ``occupied`` (H, W) and their cells' boxes ``extents``
    (:func:`new_extents`), in place (points outside the grid are dropped); True if either changed."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    c = np.floor((pts[:, 0] - frame.x0) / frame.resolution).astype(np.int64)
    r = np.floor((pts[:, 1] - frame.y0) / frame.resolution).astype(np.int64)
    ok = (r >= 0) & (r < frame.shape[0]) & (c >= 0) & (c < frame.shape[1])
    if not ok.any():
        return False
    flat = r[ok] * frame.shape[1] + c[ok]
    x, y = pts[ok, 0], pts[ok, 1]
    cells = np.unique(flat)
    before = extents.reshape(4, -1)[:, cells]  # a copy (fancy indexing)
    for k, (vals, grow) in enumerate(((x, np.minimum), (y, np.minimum), (x, np.maximum), (y, np.maximum))):
        grow.at(extents[k].reshape(-1), flat, vals)
    occupied.reshape(-1)[cells] = True
    return bool(np.any(extents.reshape(4, -1)[:, cells] != before))


def cspace_from_points(
    frame: GridFrame, occupied: np.ndarray, extents: np.ndarray, inflation: float
) -> CSpace:
    """C-space of obstacle points binned into cells, each cell with the box of its points
    (:func:`add_points`), for a disc footprint of radius ``inflation``: a centre is free when its
    distance to the nearest box — never more than to any point seen, and exact for points along an
    axis-parallel wall — exceeds ``inflation`` + res/√2; ``clearance`` is that distance where it
    decides, a lower bound on the same side elsewhere (:func:`clearance_at` measures it at any
    point). An opening loses nothing to the binning but the boxes' spread across the wall (cells
    stamped whole, their centres' distances less res/√2, lost 0.14 m on each side)."""
    res = frame.resolution
    dist = distance_transform(occupied, res)
    clear = np.empty(frame.shape)
    need = inflation + res / math.sqrt(2.0)
    extent_clearance(dist, occupied, extents, frame.x0, frame.y0, res, need, clear)
    free = clear > need
    return CSpace(frame, free, clear, float(inflation))


def clearance_at(
    frame: GridFrame, occupied: np.ndarray, extents: np.ndarray, points: np.ndarray, limit: float
) -> np.ndarray:
    """(Q,) distance (m) from each of ``points`` (Q, 2) to the nearest box of sensed points
    (:func:`cspace_from_points`' map): exact up to ``limit``, a lower bound above it, inf off the
    grid. At the points themselves — a cell centre can be res/√2 nearer an obstacle than a path
    through its cell."""
    q = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.empty(len(q))
    dist = distance_transform(occupied, frame.resolution)
    points_clearance(q, dist, occupied, extents, frame.x0, frame.y0, frame.resolution, float(limit), out)
    return out

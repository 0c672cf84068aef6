"""The obstacle world in array form, shared by every simulator, planner and plot."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from omniform.world.geometry import KIND_CIRCLE, KIND_POLYGON, KIND_SEGMENT
from omniform.world.motion import motion_offsets


@dataclass(frozen=True)
class World:
    """K obstacles as flat arrays (what the numba kernels read).

    Attributes:
        kinds: (K,) int, ``KIND_CIRCLE`` / ``KIND_POLYGON`` / ``KIND_SEGMENT``.
        circles: (K, 3) centre x, centre y, radius (zeros for non-circles).
        segments: (S, 4) x0, y0, x1, y1 of every polygon edge (in vertex order) and every wall.
        seg_range: (K, 2) int, obstacle k owns ``segments[start:stop]``.
        references: (K, 2) reference point of each obstacle (centre, vertex mean, midpoint).
        motions: per obstacle ``None`` or its motion mapping (see :func:`motion_offsets`).
    """

    kinds: np.ndarray
    circles: np.ndarray
    segments: np.ndarray
    seg_range: np.ndarray
    references: np.ndarray
    motions: tuple[Mapping | None, ...]

    @property
    def n_obstacles(self) -> int:
        return int(self.kinds.shape[0])

    @property
    def moving(self) -> np.ndarray:
        """(K,) bool, whether obstacle k moves."""
        return np.array([m is not None for m in self.motions], dtype=bool)

    def offsets(self, times: np.ndarray) -> np.ndarray:
        """(T, K, 2) displacement of every obstacle at each time in m."""
        t = np.asarray(times, dtype=np.float64)
        out = np.zeros((len(t), self.n_obstacles, 2))
        for k, m in enumerate(self.motions):
            if m is not None:
                out[:, k] = motion_offsets(self.references[k], m, t)
        return out

    @classmethod
    def from_obstacles(cls, obstacles: Iterable[Mapping]) -> World:
        """Build from obstacle mappings in the scenario format (SPEC §3).

        Each mapping has one of ``circle: {center, radius}``, ``polygon: [[x, y], ...]`` or
        ``segment: {from, to}``, and optionally ``motion``.
        """
        kinds: list[int] = []
        circles: list[list[float]] = []
        segs: list[list[float]] = []
        ranges: list[list[int]] = []
        refs: list[np.ndarray] = []
        motions: list[Mapping | None] = []
        for obs in obstacles:
            start = len(segs)
            if obs.get("circle") is not None:
                c = obs["circle"]
                centre = np.asarray(c["center"], dtype=float)
                kinds.append(KIND_CIRCLE)
                circles.append([centre[0], centre[1], float(c["radius"])])
                refs.append(centre)
            elif obs.get("polygon") is not None:
                v = np.asarray(obs["polygon"], dtype=float)
                kinds.append(KIND_POLYGON)
                circles.append([0.0, 0.0, 0.0])
                for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
                    segs.append([a[0], a[1], b[0], b[1]])
                refs.append(v.mean(axis=0))
            elif obs.get("segment") is not None:
                s = obs["segment"]
                a = np.asarray(s["from"], dtype=float)
                b = np.asarray(s["to"], dtype=float)
                kinds.append(KIND_SEGMENT)
                circles.append([0.0, 0.0, 0.0])
                segs.append([a[0], a[1], b[0], b[1]])
                refs.append((a + b) / 2)
            else:
                raise ValueError(f"obstacle has no shape: {dict(obs)!r}")
            ranges.append([start, len(segs)])
            motions.append(dict(obs["motion"]) if obs.get("motion") else None)
        return cls(
            kinds=np.asarray(kinds, dtype=np.int64),
            circles=np.asarray(circles, dtype=np.float64).reshape(-1, 3),
            segments=np.asarray(segs, dtype=np.float64).reshape(-1, 4),
            seg_range=np.asarray(ranges, dtype=np.int64).reshape(-1, 2),
            references=np.asarray(refs, dtype=np.float64).reshape(-1, 2),
            motions=tuple(motions),
        )

"""Per-episode start positions: the scenario's starts plus Gaussian noise, redrawn where infeasible."""

from __future__ import annotations

import numpy as np

from omniform.simulation.seeds import standard_normals
from omniform.world.geometry import signed_distances
from omniform.world.world import World

MIN_POINT_SEPARATION = 1e-3  # m; two point robots closer than this count as "on each other"


class StartError(ValueError):
    """No feasible start could be drawn within the redraw budget."""


def episode_seed(base_seed: int, episode: int) -> int:
    """Seed of episode ``episode`` of a batch started with ``base_seed``.

    Episode b of a batch with seed S is the same run as episode 0 of a batch with seed S + b.
    """
    return int(base_seed) + int(episode)


def draw_start(
    start: np.ndarray,
    sd: float,
    radius: float,
    world: World,
    offsets0: np.ndarray,
    seed: int,
    max_redraws: int,
) -> tuple[np.ndarray, int]:
    """One episode's start positions.

    Args:
        start: (N, 2) nominal starts in m.
        sd: standard deviation of the noise on each coordinate in m.
        radius: body radius in m.
        world: obstacles.
        offsets0: (K, 2) obstacle displacement at t = 0.
        seed: the episode seed.
        max_redraws: redraw budget over all robots.

    Returns:
        ``(positions (N, 2), redraws)``.
    """
    rng = np.random.default_rng(seed)
    n = start.shape[0]
    pos = start + sd * rng.standard_normal((n, 2)) if sd > 0 else start.astype(np.float64).copy()
    redraws = 0
    while True:
        bad = infeasible(pos, radius, world, offsets0)
        if not bad.any():
            return pos, redraws
        i = int(np.argmax(bad))
        if sd <= 0:
            raise StartError(f"robot {i}'s start {pos[i].tolist()} is inside an obstacle or on another robot")
        redraws += 1
        if redraws > max_redraws:
            raise StartError(
                f"no collision-free start found after {max_redraws} redraws "
                f"(start_noise_sd={sd} m); lower the noise or move the starts"
            )
        pos[i] = start[i] + sd * rng.standard_normal(2)


def infeasible(pos: np.ndarray, radius: float, world: World, offsets0: np.ndarray) -> np.ndarray:
    """(..., N) bool: robot i's start overlaps an obstacle or an earlier robot (index < i).

    Args:
        pos: (..., N, 2) start positions of one or many episodes.
    """
    n = pos.shape[-2]
    bad = np.zeros(pos.shape[:-1], dtype=bool)
    if world.n_obstacles:
        bad |= np.any(signed_distances(world, pos, offsets0) <= radius, axis=-1)
    min_sep = max(2.0 * radius, MIN_POINT_SEPARATION)
    diff = pos[..., :, None, :] - pos[..., None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    earlier = np.tril(np.ones((n, n), dtype=bool), k=-1)
    bad |= np.any((dist < min_sep) & earlier, axis=-1)
    return bad


def draw_starts(
    start: np.ndarray,
    sd: float,
    radius: float,
    world: World,
    offsets0: np.ndarray,
    seeds: list[int],
    max_redraws: int,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`draw_start` for many episodes: (B, N, 2) starts and (B,) redraw counts.

    The first draws of all episodes are made together (the draws of ``default_rng(seed)``, by
    :func:`omniform.simulation.seeds.standard_normals`) and checked in one vectorized call; only
    episodes with an infeasible draw go through the redraw loop, so each episode's result is
    exactly the one :func:`draw_start` gives for its seed alone.
    """
    n = start.shape[0]
    b = len(seeds)
    if sd > 0:
        pos = start[None] + sd * standard_normals(seeds, (n, 2))
    else:
        pos = np.broadcast_to(start.astype(np.float64), (b, n, 2)).copy()
    redraws = np.zeros(b, dtype=np.int64)
    bad = infeasible(pos, radius, world, offsets0).any(axis=-1) if b else np.zeros(0, dtype=bool)
    for e in np.flatnonzero(bad):
        pos[e], redraws[e] = draw_start(start, sd, radius, world, offsets0, seeds[e], max_redraws)
    return pos, redraws

"""Per-episode start positions: the scenario's starts plus Gaussian noise, redrawn where infeasible."""

from __future__ import annotations

import numpy as np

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
    start: np.ndarray, sd: float, radius: float, world: World, offsets0: np.ndarray, seed: int, max_redraws: int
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
    min_sep = max(2.0 * radius, MIN_POINT_SEPARATION)
    for i in range(n):
        while True:
            ok = True
            if world.n_obstacles:
                ok = bool(np.all(signed_distances(world, pos[i], offsets0) > radius))
            if ok and i:
                ok = bool(np.all(np.hypot(*(pos[:i] - pos[i]).T) >= min_sep))
            if ok:
                break
            if sd <= 0:
                raise StartError(f"robot {i}'s start {pos[i].tolist()} is inside an obstacle or on another robot")
            redraws += 1
            if redraws > max_redraws:
                raise StartError(
                    f"no collision-free start found after {max_redraws} redraws "
                    f"(start_noise_sd={sd} m); lower the noise or move the starts"
                )
            pos[i] = start[i] + sd * rng.standard_normal(2)
    return pos, redraws

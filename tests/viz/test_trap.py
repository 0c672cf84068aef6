"""The figure of a ``trapped`` episode, and the split pair it draws (issue 18)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from omniform.config import load_scenario
from omniform.experiments.outputs import final_split, scene_from_scenario
from omniform.simulation.engine import run_batch
from omniform.viz.trap import plot_trapped


def test_a_trapped_thesis_episode_is_drawn_with_its_split_pair(tmp_path: Path) -> None:
    # seed 500 of the thesis example at 10 ms steps: the thesis law ends split around the circle
    # at (1, 4) (tests/simulation/test_trapped.py); 60 s are enough for the trap to set in
    s = load_scenario(
        "thesis-numerical",
        ["robots.start_noise_sd=1", "controller.variant=thesis", "sim.t_max=60", "sim.dt=0.01"],
    )
    batch = run_batch(s, episodes=1, seed=500, log_episodes=(0,))
    assert batch.results[0].failure == "trapped"
    traj = batch.trajectories[0]
    split = final_split(s, traj)
    assert split is not None
    i, j = split
    # independently: the circle's centre projects inside the segment between the two robots, and
    # that segment passes within radius + R_safe (0.75 + 0.5 m) of it
    a, b = traj.positions[-1, i], traj.positions[-1, j]
    centre = np.array([1.0, 4.0])
    u = float(np.dot(centre - a, b - a) / np.dot(b - a, b - a))
    assert 0.0 < u < 1.0
    assert np.linalg.norm(a + u * (b - a) - centre) < 1.25
    # the unsplit start: no pair
    start = replace(traj, positions=traj.positions[:1], obstacle_offsets=traj.obstacle_offsets[:1])
    assert final_split(s, start) is None

    out = plot_trapped(scene_from_scenario(s), traj, tmp_path / "trap.png", split)
    image = mpimg.imread(out)
    assert image.shape[0] > 500 and image.shape[1] > 1000
    # the split edge is drawn in tab:red (0.839, 0.153, 0.157)
    red = np.all(np.abs(image[..., :3] - np.array([0.839, 0.153, 0.157])) < 0.03, axis=-1)
    assert red.sum() > 50

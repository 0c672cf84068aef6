"""The payload figure is written headless and shows the replayed offset."""

from __future__ import annotations

import numpy as np
from matplotlib.image import imread

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch
from omniform.simulation.payload import payload_tables, payload_track
from omniform.viz.payload import plot_payload


def test_payload_figure_is_written(tmp_path) -> None:
    s = load_scenario("exp2-plate", ["controller.safety.enabled=false", "sim.t_max=5"])
    batch = run_batch(s, episodes=1, log_episodes=(0,))
    traj = batch.trajectories[0]
    out = plot_payload(s, traj, tmp_path / "deep" / "payload.png")
    img = imread(out)
    assert img.shape[0] > 300 and img.shape[1] > 600 and float(img.std()) > 0.01
    # the replay starts from the start noise: the same offset as the engine's first step
    track = payload_track(np.asarray(traj.positions), float(traj.t[1] - traj.t[0]), payload_tables(s))
    assert track[0, 0] > 0 and track[0, 0] <= batch.results[0].extras["payload_max_offset"] + 1e-12
    assert not np.isnan(track).any()

"""The payload's offset over one episode (docs/transport.md).

:func:`plot_payload` replays the 2D payload check (:func:`omniform.simulation.payload.payload_track`)
over the logged positions of an episode and draws, against time, the largest offset of a supporting
robot from its place under the payload and the margin left to a drop, with the support margin δ the
payload's geometry allows (``config.payload.support_margin``): while the offset stays below δ the
payload cannot drop. The replay runs at the logging period (``sim.log_every`` steps); the engines'
own check runs every step, and a MuJoCo run's keys come from the simulated body, not from this replay.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from omniform.simulation.payload import payload_tables, payload_track
from omniform.simulation.trajectory import Trajectory

__all__ = ["plot_payload"]


def plot_payload(scenario: Any, traj: Trajectory, path: str | Path, dpi: int = 110) -> Path:
    """Offset and margin of the payload over one logged episode of ``scenario``, written as a PNG.

    Args:
        scenario: the scenario (with a ``payload``) the episode ran.
        traj: the logged episode (positions (T, N, 2) every ``traj.t[1] − traj.t[0]`` s).
        path: output file (parent folders are created).
        dpi: resolution of the PNG.

    Returns:
        The path written.
    """
    from omniform.config.payload import support_margin

    t = np.asarray(traj.t, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else float(scenario.sim.dt)
    track = payload_track(np.asarray(traj.positions, dtype=np.float64), dt, payload_tables(scenario))
    delta = support_margin(scenario)
    fig = Figure(figsize=(10.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(t, track[:, 0], color="tab:blue", linewidth=1.4, label="largest offset of a robot under it")
    ax.plot(t, track[:, 1], color="tab:orange", linewidth=1.2, label="margin left to a drop")
    ax.axhline(delta, color="tab:green", linestyle="--", linewidth=1.2,
               label=f"support margin δ = {delta * 100:.1f} cm")
    ax.axhline(0.0, color="k", linewidth=1.0)
    dropped = np.flatnonzero(np.isnan(track[:, 0]))
    if dropped.size:
        ax.axvline(t[dropped[0]], color="tab:red", linewidth=1.2, label="dropped")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("m")
    ax.set_title(f"{scenario.name}: payload offset over time (episode {traj.episode})", fontsize=11)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="upper right", fontsize=8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight", pad_inches=0.15)
    return out

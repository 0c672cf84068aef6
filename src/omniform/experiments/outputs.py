"""Files written by ``omniform run --out DIR``: figures, animation, trajectories, summary."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from omniform.simulation.engine import BatchResult
from omniform.viz.scene import ObstacleDrawing, SceneDrawing

log = logging.getLogger(__name__)


def scene_from_scenario(scenario: Any) -> SceneDrawing:
    """What the figures draw, from a validated scenario."""
    obstacles = []
    for o in scenario.world.obstacles:
        if o.circle is not None:
            points, radius = [o.circle.center], float(o.circle.radius)
        elif o.polygon is not None:
            points, radius = o.polygon, 0.0
        else:
            points, radius = [o.segment.from_, o.segment.to], 0.0
        obstacles.append(ObstacleDrawing(o.kind, np.asarray(points), radius, o.is_moving))
    g = scenario.goal
    return SceneDrawing(
        obstacles=tuple(obstacles),
        safe_distance=float(scenario.controller.safe_distance),
        goal=np.asarray(g.final_goal, dtype=float),
        waypoints=None if g.waypoints is None else np.asarray(g.waypoints, dtype=float),
        goal_tolerance=float(g.tolerance),
        robot_radius=float(scenario.robots.radius),
        edges=scenario.formation.edge_array(),
        desired=np.asarray(scenario.formation.positions, dtype=float),
        title=f"{scenario.name} ({scenario.controller.type}, {scenario.controller.variant})",
    )


def final_split(scenario: Any, traj: Any) -> tuple[int, int] | None:
    """The two robots either side of an obstacle at the last logged state of ``traj``
    (:func:`omniform.simulation.trap.split_pair`), or None when the formation is not split."""
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.near import observe_world
    from omniform.simulation.trap import split_pair

    c = compile_scenario(scenario)
    w = c.world
    p = np.ascontiguousarray(np.asarray(traj.positions, dtype=float)[-1])
    off = np.ascontiguousarray(np.asarray(traj.obstacle_offsets, dtype=float)[-1])
    n = p.shape[0]
    cp = np.zeros((n, w.n_obstacles, 3))
    pair = np.zeros((n, n))
    observe_world(p, w.kinds, w.circles, w.segments, w.seg_range, off, cp, pair)
    k, i, j = split_pair(p, cp, w.kinds, w.circles, w.segments, w.seg_range, off, c.params)
    return None if k < 0 else (int(i), int(j))


def write_outputs(
    scenario: Any,
    batch: BatchResult,
    summary: dict[str, Any],
    out: Path,
    animation: str = "gif",
    progress: bool = True,
) -> list[Path]:
    """Write summary.json, then per logged episode trajectories, Fig. 5.1 / 5.2-style PNGs and an
    animation; with a payload also ``<episode>_payload.png`` (:func:`omniform.viz.payload.plot_payload`);
    for a ``trapped`` episode also ``<episode>_trapped.png``
    (:func:`omniform.viz.trap.plot_trapped`: its paths, ζ and progress, the split pair in red).

    Returns the paths written.
    """
    from omniform.control.safety import params as SP  # noqa: N812
    from omniform.viz.animation import write_animation
    from omniform.viz.clearance import plot_clearance
    from omniform.viz.figures import plot_distance_errors, plot_run

    out.mkdir(parents=True, exist_ok=True)
    written = []
    p = out / "summary.json"
    p.write_text(json.dumps(summary, indent=2) + "\n")
    written.append(p)
    scene = scene_from_scenario(scenario)
    prm = SP.build_safety_params(scenario)
    # the barrier's margin as the simulators run it (with the actuator profile's allowance)
    margin = float(prm[SP.MARGIN] + prm[SP.ALLOWANCE]) if prm[SP.ENABLED] > 0.5 else None
    for e, traj in sorted(batch.trajectories.items()):
        stem = f"episode{e:04d}"
        npz = out / f"{stem}_trajectories.npz"
        traj.save_npz(npz)
        written.append(npz)
        written.append(plot_run(scene, traj, out / f"{stem}_paths.png"))
        written.append(plot_distance_errors(scene, traj, out / f"{stem}_distance_errors.png"))
        written.append(plot_clearance(scene, traj, out / f"{stem}_clearance.png", margin=margin))
        if getattr(scenario, "payload", None) is not None:
            from omniform.viz.payload import plot_payload

            written.append(plot_payload(scenario, traj, out / f"{stem}_payload.png"))
        if e < len(batch.results) and batch.results[e].failure == "trapped":
            from omniform.viz.trap import plot_trapped

            split = final_split(scenario, traj)
            written.append(plot_trapped(scene, traj, out / f"{stem}_trapped.png", split))
        written.append(write_animation(scene, traj, out / f"{stem}_animation.{animation}", progress=progress))
        if getattr(scenario, "backend", "batch") == "mujoco":
            from omniform.simulation.mujoco.render import write_video

            # the physics run rendered by MuJoCo from its camera (robots, obstacles, goal)
            written.append(write_video(scenario, traj, out / f"{stem}_mujoco.mp4", progress=progress))
    return written

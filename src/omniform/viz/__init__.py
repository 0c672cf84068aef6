"""omniform.viz: figures and animations of logged episodes (matplotlib, Agg backend).

Viz draws from a plain :class:`~omniform.viz.scene.SceneDrawing` plus a
:class:`~omniform.simulation.trajectory.Trajectory`; it does not read scenario files.
"""

from omniform.viz.animation import write_animation
from omniform.viz.figures import plot_distance_errors, plot_run
from omniform.viz.scene import ObstacleDrawing, SceneDrawing, safe_outline

__all__ = [
    "ObstacleDrawing",
    "SceneDrawing",
    "plot_distance_errors",
    "plot_run",
    "safe_outline",
    "write_animation",
]

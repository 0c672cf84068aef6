"""omniform.viz: figures and animations of logged episodes (matplotlib, Agg backend).

Viz draws from a plain :class:`~omniform.viz.scene.SceneDrawing` plus a
:class:`~omniform.simulation.trajectory.Trajectory`; it does not read scenario files.
"""

import matplotlib

matplotlib.use("Agg")  # before the figure modules: they draw headless

from omniform.viz.animation import write_animation
from omniform.viz.figures import plot_distance_errors, plot_run
from omniform.viz.scene import ObstacleDrawing, SceneDrawing, safe_outline
from omniform.viz.success_bars import plot_success_bars
from omniform.viz.trap import plot_trapped

__all__ = [
    "ObstacleDrawing",
    "SceneDrawing",
    "plot_distance_errors",
    "plot_run",
    "plot_success_bars",
    "plot_trapped",
    "safe_outline",
    "write_animation",
]

"""omniform: distributed formation control of omni-wheeled robots with dynamic obstacle avoidance.

Folders follow the architecture of SPEC §1 (docs/architecture.md): ``core`` (the types, part
protocols and registry every layer imports), ``config`` (scenario files), ``world`` (obstacle
geometry), ``formation`` (graph and Laplacian), ``models`` (actuator profile, mecanum kinematics),
``control`` (the control laws, local information only, one per-robot step each), ``perception``
(lidar scans → neighbours and obstacles), ``planning`` (global paths), ``simulation`` (the episode
stepper, the fused kernel, sensors, plants, MuJoCo), ``deploy`` (ROS 2 nodes), ``metrics``,
``experiments`` (run summaries, sweeps, reports), ``viz`` (figures) and ``cli`` (the ``omniform``
command). ``register`` and ``register_shape`` add parts a scenario can name (``plugins:``).
"""

from omniform.core.jit import invalidate_stale_cache as _invalidate_stale_cache

# before any compiled function is loaded from numba's on-disk cache
_invalidate_stale_cache()

from omniform.core.registry import register, register_shape  # noqa: E402
from omniform.core.types import RobotObservation  # noqa: E402

__version__ = "0.1.0"
__all__ = ["RobotObservation", "__version__", "register", "register_shape"]

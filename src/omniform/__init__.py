"""omniform: distributed formation control of omni-wheeled robots with dynamic obstacle avoidance.

Folders follow the architecture of SPEC §1: ``config`` (scenario files), ``world`` (obstacle
geometry), ``formation`` (graph and Laplacian), ``models`` (actuator profile, mecanum kinematics),
``control`` (the control laws, local information only), ``simulation`` (the batch engine),
``metrics`` (success and failure causes), ``experiments`` (run summaries), ``viz`` (figures) and
``cli`` (the ``omniform`` command).
"""

from omniform.core.jit import invalidate_stale_cache as _invalidate_stale_cache

__version__ = "0.1.0"

# before any compiled function is loaded from numba's on-disk cache
_invalidate_stale_cache()

"""omniform: distributed formation control of omni-wheeled robots with dynamic obstacle avoidance.

Folders follow the architecture of SPEC §1 (docs/architecture.md): ``core`` (the types, part
protocols and registry every layer imports), ``config`` (scenario files), ``world`` (obstacle
geometry), ``formation`` (graph and Laplacian), ``models`` (actuator profile, mecanum kinematics),
``control`` (the control laws, local information only, one per-robot step each), ``perception``
(lidar scans → neighbours and obstacles), ``planning`` (global paths), ``simulation`` (the episode
stepper, the fused kernel, sensors, plants, MuJoCo), ``deploy`` (ROS 2 nodes), ``metrics``,
``experiments`` (run summaries, sweeps, reports), ``viz`` (figures) and ``cli`` (the ``omniform``
command). ``register`` and ``register_shape`` add parts a scenario can name (``plugins:``).

The Python API (``docs/api.md``) is at the top level and imported on first use, so ``import
omniform`` stays cheap: ``load_scenario``, ``run`` (a Monte-Carlo batch, as ``omniform run``) with
its ``RunResult`` of ``EpisodeResult`` records, ``make_setup`` and the ``EpisodeStepper`` for
stepping episodes yourself. The learning environments are ``omniform.envs`` (Gymnasium, PettingZoo).
"""

from typing import TYPE_CHECKING, Any

from omniform.core.jit import invalidate_stale_cache as _invalidate_stale_cache

# before any compiled function is loaded from numba's on-disk cache
_invalidate_stale_cache()

from omniform.core.registry import register, register_shape  # noqa: E402
from omniform.core.types import RobotObservation  # noqa: E402

if TYPE_CHECKING:
    from omniform.api import RunResult, make_setup, run
    from omniform.config import Scenario, ScenarioError, load_scenario
    from omniform.core.types import Observation, Odometry, Setup
    from omniform.simulation.engine import BatchResult, EpisodeResult
    from omniform.simulation.stepper import EpisodeStepper, SteppedRun
    from omniform.simulation.trajectory import Trajectory

__version__ = "0.1.0"

#: name → module of the lazily imported API (``__getattr__``)
_LAZY = {
    "load_scenario": "omniform.config",
    "Scenario": "omniform.config",
    "ScenarioError": "omniform.config",
    "run": "omniform.api",
    "make_setup": "omniform.api",
    "RunResult": "omniform.api",
    "BatchResult": "omniform.simulation.engine",
    "EpisodeResult": "omniform.simulation.engine",
    "EpisodeStepper": "omniform.simulation.stepper",
    "SteppedRun": "omniform.simulation.stepper",
    "Trajectory": "omniform.simulation.trajectory",
    "Setup": "omniform.core.types",
    "Observation": "omniform.core.types",
    "Odometry": "omniform.core.types",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'omniform' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # found directly from now on
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = [
    "BatchResult",
    "EpisodeResult",
    "EpisodeStepper",
    "Observation",
    "Odometry",
    "RobotObservation",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "Setup",
    "SteppedRun",
    "Trajectory",
    "__version__",
    "load_scenario",
    "make_setup",
    "register",
    "register_shape",
    "run",
]

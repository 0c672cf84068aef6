"""Learning environments over the episode stepper (``docs/api.md``): Gymnasium and PettingZoo.

Importing this package registers ``omniform/Formation-v0``::

    import gymnasium, omniform.envs
    env = gymnasium.make("omniform/Formation-v0", scenario="exp2-two-obstacles")
    envs = gymnasium.make_vec("omniform/Formation-v0", num_envs=1000, scenario="exp2-two-obstacles")
    agents = omniform.envs.parallel_env(scenario="exp2-two-obstacles")   # PettingZoo, one agent per robot

Needs the ``envs`` extra (``pip install 'omniform[envs]'``: gymnasium, pettingzoo).
"""

from __future__ import annotations

from typing import Any

try:
    import gymnasium
except ImportError as err:
    raise ImportError("omniform.envs needs gymnasium and pettingzoo: pip install 'omniform[envs]'") from err

from omniform.envs.core import FormationCore
from omniform.envs.formation import FormationEnv
from omniform.envs.observation import ObservationLayout
from omniform.envs.policies import ControllerPolicy, dwa_policy, reactive_policy
from omniform.envs.reward import FormationReward, StepOutcome
from omniform.envs.vector import FormationVectorEnv

ENV_ID = "omniform/Formation-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="omniform.envs.formation:FormationEnv",
        vector_entry_point="omniform.envs.vector:FormationVectorEnv",
    )


def parallel_env(**kwargs: Any) -> Any:
    """A PettingZoo parallel environment, one agent per robot
    (:class:`~omniform.envs.parallel.FormationParallelEnv`; keyword arguments as its own)."""
    try:
        from omniform.envs.parallel import FormationParallelEnv
    except ImportError as err:
        raise ImportError(
            "omniform.envs.parallel_env needs pettingzoo: pip install 'omniform[envs]'"
        ) from err
    return FormationParallelEnv(**kwargs)


__all__ = [
    "ENV_ID",
    "ControllerPolicy",
    "FormationCore",
    "FormationEnv",
    "FormationReward",
    "FormationVectorEnv",
    "ObservationLayout",
    "StepOutcome",
    "dwa_policy",
    "parallel_env",
    "reactive_policy",
]

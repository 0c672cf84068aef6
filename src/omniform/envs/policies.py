"""Baseline policies: the project's controllers driving an environment, to compare a learner with.

A :class:`ControllerPolicy` is the batch part of a registered controller (``reactive``, ``dwa``
or a plugin's) run on the environment's own state: every robot's odometry and local observation
of the current step, exactly what the controller gets in ``omniform run``. It maps that state to
the action, so ``env.step(policy())`` drives the robots as the controller would (with the
reactive law and the environment's ζ law the same, the trajectory is the stepped engine's).

    env = gymnasium.make("omniform/Formation-v0", scenario="exp2-two-obstacles")
    policy = reactive_policy(env)
    obs, info = env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
"""

from __future__ import annotations

from typing import Any

import numpy as np

from omniform.core.registry import entry, make_part
from omniform.envs.core import FormationCore


def core_of(env: Any) -> FormationCore:
    """The :class:`FormationCore` under a (possibly wrapped) omniform environment."""
    inner = getattr(env, "unwrapped", env)
    core = getattr(inner, "core", None)
    if not isinstance(core, FormationCore):
        raise ValueError(f"{type(env).__name__} is not an omniform environment (no FormationCore)")
    return core


class ControllerPolicy:
    """A registered controller as a policy of an omniform environment.

    Args:
        env: a single, vector or PettingZoo omniform environment (wrappers are looked through).
        controller: the registered controller's name (``core.registry``).

    Calling it (the observation argument is accepted and not read: the controller senses for
    itself) gives the action in the environment's own form: (N, 2) for the single environment,
    (B, N, 2) for the vector one, ``{agent: (2,)}`` for PettingZoo.
    """

    def __init__(self, env: Any, controller: str) -> None:
        entry("controller", controller)
        self.env = env
        self.core = core_of(env)
        self.controller = controller
        self._part: Any = None
        self._generation = -1
        self._at = -1
        self._u = np.zeros(self.core.action_shape)

    def command(self) -> np.ndarray:
        """(B, N, 2) the controller's commands for the environment's current step (m/s)."""
        core = self.core
        if core.zeta_law == self.controller and core.law is not None:
            return core.law_command  # the environment ran this law on this step already
        st = core.stepper
        if self._generation != core.generation:
            self._part = make_part("controller", self.controller, core.setup)
            self._generation = core.generation
            self._at = -1
        if self._at != st.step_index:
            assert core.odometry is not None and core.observation is not None
            u, _ = self._part.command(
                st.step_index, core.odometry, core.observation, st.centroid(), st.active
            )
            np.copyto(self._u, u)
            self._at = st.step_index
        return self._u

    def __call__(self, observation: Any = None) -> Any:
        u = self.command()
        form = getattr(getattr(self.env, "unwrapped", self.env), "action_from_batch", None)
        return form(u) if form is not None else u


def reactive_policy(env: Any) -> ControllerPolicy:
    """The reactive law (eqs. 3.2–3.11) as a policy of ``env``."""
    return ControllerPolicy(env, "reactive")


def dwa_policy(env: Any) -> ControllerPolicy:
    """The DWA variant (eqs. 3.12–3.14) as a policy of ``env``."""
    return ControllerPolicy(env, "dwa")

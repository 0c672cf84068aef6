"""``omniform.envs.parallel_env(scenario=...)``: a PettingZoo parallel environment, one agent per
robot, each with the spaces of one row of ``omniform/Formation-v0``."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from omniform.config import Scenario
from omniform.config.limits import MAX_SEED
from omniform.envs.core import FormationCore
from omniform.envs.formation import episode_info
from omniform.envs.reward import RewardFn


class FormationParallelEnv(ParallelEnv[str, np.ndarray, np.ndarray]):
    """One episode of a scenario; agent ``robot_i`` is robot i.

    Observation of an agent: (F,) float32, its row of ``FormationEnv``'s observation; action: (2,)
    float32, its velocity command (m/s, components within ±``actuator.max_speed``; a live agent
    left out of the actions gets a zero command). Every agent gets the team reward (default
    :class:`~omniform.envs.reward.FormationReward`) and the episode ends for all of them at once
    (terminated on ``success``/``collision``/``waypoint``, truncated at ``sim.t_max`` or a stall),
    after which ``agents`` is empty. Infos as ``FormationEnv``'s, per agent.

    Args:
        scenario, overrides, reward, zeta_law, nearest_obstacles, threads: as ``FormationEnv``.
    """

    metadata: dict[str, Any] = {"name": "omniform_formation_v0", "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        scenario: Scenario | str | Path = "exp2-two-obstacles",
        *,
        overrides: tuple[str, ...] | list[str] = (),
        reward: RewardFn | None = None,
        zeta_law: str | None = "reactive",
        nearest_obstacles: int = 4,
        threads: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (none is)")
        self.core = FormationCore(
            scenario, 1, overrides=overrides, reward=reward, zeta_law=zeta_law,
            nearest_obstacles=nearest_obstacles, threads=threads,
        )  # fmt: skip
        core = self.core
        low, high = core.layout.bounds()
        self.possible_agents = [f"robot_{i}" for i in range(core.robots)]
        self.agents: list[str] = []
        self.render_mode = None
        self._obs_space = spaces.Box(low, high, shape=(core.layout.size,), dtype=np.float32)
        self._act_spaces = {
            a: spaces.Box(-core.max_speed, core.max_speed, shape=(2,), dtype=np.float32)
            for a in self.possible_agents
        }
        self._obs_spaces = dict.fromkeys(self.possible_agents, self._obs_space)
        self._rng = np.random.default_rng()
        self._u = np.zeros(core.action_shape)

    @functools.cache  # noqa: B019 (the spaces live as long as the environment; PettingZoo wants one object)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[agent]

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """A new episode: with ``seed`` S the start is episode 0 of ``omniform run --seed S``; without,
        a seed drawn from the environment's generator (itself seeded by the last ``seed`` given)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        base = seed if seed is not None else int(self._rng.integers(0, MAX_SEED))
        obs = self.core.reset(base)
        self.agents = list(self.possible_agents)
        return self._per_agent(obs), self._infos()

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]
    ]:
        if not self.agents:
            raise RuntimeError("the episode has ended (no agents); call reset() first")
        u = self._u
        u[:] = 0.0
        for name, a in actions.items():
            if name not in self.agents:
                raise ValueError(f"no live agent {name!r}; agents: {', '.join(self.agents)}")
            u[0, self.possible_agents.index(name)] = np.asarray(a, dtype=np.float64).reshape(2)
        obs, reward, terminated, truncated = self.core.step(u)
        live = self.agents
        out = (
            self._per_agent(obs),
            dict.fromkeys(live, float(reward[0])),
            dict.fromkeys(live, bool(terminated[0])),
            dict.fromkeys(live, bool(truncated[0])),
            self._infos(),
        )
        if terminated[0] or truncated[0]:
            self.agents = []
        return out

    def action_from_batch(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Every live agent's action for a batch command (1, N, 2) (the baseline policies' form)."""
        return {a: u[0, self.possible_agents.index(a)].copy() for a in self.agents}

    def _per_agent(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[0, i].copy() for i, a in enumerate(self.possible_agents) if a in self.agents}

    def _infos(self) -> dict[str, dict[str, Any]]:
        info = episode_info(self.core)
        return {a: dict(info) for a in self.agents}

"""``omniform/Formation-v0``: one episode of a scenario, one agent commanding every robot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from omniform.config import Scenario
from omniform.config.limits import MAX_SEED
from omniform.core.types import STATUS_NAMES
from omniform.envs.core import FormationCore, outcome_name
from omniform.envs.reward import RewardFn
from omniform.simulation import scoring as S  # noqa: N812

#: ``info["outcome"]`` of each status code (``core.types.ST_*``), looked up once
OUTCOME_NAMES = tuple(outcome_name(code) for code in range(len(STATUS_NAMES)))


class FormationEnv(gym.Env[np.ndarray, np.ndarray]):
    """A Gymnasium environment over one episode of a scenario (``docs/api.md``).

    Observation: (N, F) float32, row i robot i's local view (``envs.observation``). Action: (N, 2)
    float32 velocity commands (m/s, world axes), each component within ±``actuator.max_speed`` in
    the space; a command is applied as given (not clipped) and the plant's actuator profile bounds
    the speed and acceleration, as for the project's controllers. Reward:
    ``reward(StepOutcome)``, default :class:`~omniform.envs.reward.FormationReward`. Terminated on
    ``success``, ``collision`` or ``waypoint``; truncated at ``sim.t_max`` or when the scorer's
    stall clock ends the episode (``envs.core``).

    Args:
        scenario: a built-in name, a YAML path or a :class:`Scenario`; default ``exp2-two-obstacles``.
        overrides: ``"key=value"`` overrides, as ``omniform run --set``.
        reward, zeta_law, nearest_obstacles, threads: as :class:`~omniform.envs.core.FormationCore`.
        render_mode: none is supported (figures: ``omniform run --out``).

    ``info``: ``outcome`` (``running``, ``success`` or the failure's name), ``t`` (s),
    ``formation_error`` (m).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's class attribute)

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
        n = core.robots
        low, high = core.layout.bounds()
        self.observation_space = spaces.Box(
            np.tile(low, (n, 1)), np.tile(high, (n, 1)), shape=(n, core.layout.size), dtype=np.float32
        )
        self.action_space = spaces.Box(-core.max_speed, core.max_speed, shape=(n, 2), dtype=np.float32)
        self.render_mode = None
        self._started = False
        self._row = core.obs[0]  # (N, F) view of the core's buffer, written in place at every step

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new episode: with ``seed`` S the start is episode 0 of ``omniform run --seed S``; without,
        a seed drawn from the environment's generator."""
        super().reset(seed=seed)
        base = seed if seed is not None else int(self.np_random.integers(0, MAX_SEED))
        obs = self.core.reset(base)
        self._started = True
        return obs[0].copy(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        _, reward, terminated, truncated = self.core.step(action)
        # .item() gives the Python bool of the core's bool buffers without a NumPy scalar between
        return self._row.copy(), float(reward[0]), terminated.item(0), truncated.item(0), self._info()

    def action_from_batch(self, u: np.ndarray) -> np.ndarray:
        """This environment's action for a batch command (1, N, 2): the (N, 2) row, float64 as the
        controllers compute it (the baseline policies' form)."""
        return u[0].copy()

    def _info(self) -> dict[str, Any]:
        return episode_info(self.core)


def episode_info(core: FormationCore) -> dict[str, Any]:
    """The ``info`` of a B = 1 environment's current step: ``outcome``, ``t`` (s), ``formation_error`` (m)."""
    st = core.stepper
    sc = st.score  # (1, ·); .item() reads a Python float directly
    return {
        "outcome": OUTCOME_NAMES[int(sc.item(0, S.M_STATUS))],
        "t": st.t,
        "formation_error": sc.item(0, S.M_EF_FINAL),
    }

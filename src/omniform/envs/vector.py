"""``gymnasium.make_vec("omniform/Formation-v0", num_envs=B)``: B episodes stepped at once by one
batched :class:`~omniform.simulation.stepper.EpisodeStepper` (numba over episodes, no processes)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from omniform.config import Scenario
from omniform.config.limits import MAX_SEED
from omniform.envs.core import FormationCore
from omniform.envs.reward import RewardFn
from omniform.simulation import scoring as S  # noqa: N812


class FormationVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """B episodes of a scenario in lockstep, each as :class:`~omniform.envs.formation.FormationEnv`.

    Observations (B, N, F) float32, actions (B, N, 2), rewards, ``terminations`` and
    ``truncations`` (B,). The episodes share one clock (the stepper's, which moving obstacles
    follow), so they are reset together: autoreset is off (``AutoresetMode.DISABLED``); an episode
    that ended reports its end once, then reward 0 and its last observation while the others run;
    :attr:`done` says when all have ended and ``reset()`` starts B new ones (a ``reset_mask`` of
    fewer than all episodes is refused). Every episode ends by ``sim.t_max``.

    Args:
        num_envs: B.
        scenario, overrides, reward, zeta_law, nearest_obstacles, threads: as ``FormationEnv``.

    ``infos``: ``outcome`` (B,) codes (``core.types.ST_*``; 0 running) with its ``_outcome`` mask
    set for the episodes that ended at this step.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.DISABLED, "render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Scenario | str | Path = "exp2-two-obstacles",
        *,
        overrides: tuple[str, ...] | list[str] = (),
        reward: RewardFn | None = None,
        zeta_law: str | None = "reactive",
        nearest_obstacles: int = 4,
        threads: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (none is)")
        self.core = FormationCore(
            scenario, num_envs, overrides=overrides, reward=reward, zeta_law=zeta_law,
            nearest_obstacles=nearest_obstacles, threads=threads,
        )  # fmt: skip
        core = self.core
        n = core.robots
        low, high = core.layout.bounds()
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(
            np.tile(low, (n, 1)), np.tile(high, (n, 1)), shape=(n, core.layout.size), dtype=np.float32
        )
        self.single_action_space = spaces.Box(-core.max_speed, core.max_speed, shape=(n, 2), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._started = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """B new episodes: with ``seed`` S, episode b is episode b of ``omniform run --seed S``."""
        mask = (options or {}).get("reset_mask")
        if mask is not None and not np.all(mask):
            raise ValueError(
                "reset_mask: the episodes of a FormationVectorEnv run in lockstep (one clock) and are reset "
                "together; reset() without a mask when `done` is True"
            )
        super().reset(seed=seed)
        if seed is None:
            rng = self.np_random
            seed = int(rng.integers(0, MAX_SEED - self.num_envs))
        obs = self.core.reset(seed)
        self._started = True
        return obs.copy(), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated = self.core.step(actions)
        ended = terminated | truncated
        info: dict[str, Any] = {}
        if ended.any():
            info = {"outcome": self.core.stepper.score[:, S.M_STATUS].astype(np.int64), "_outcome": ended}
        return obs.copy(), reward.copy(), terminated.copy(), truncated.copy(), info

    @property
    def done(self) -> bool:
        """True once every episode ended (time to ``reset()``)."""
        return not self._started or not bool(self.core.stepper.active.any())

    def action_from_batch(self, u: np.ndarray) -> np.ndarray:
        """This environment's action for a batch command (B, N, 2): itself (float64)."""
        return u

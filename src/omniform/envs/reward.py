"""Rewards of the learning environments: any callable ``reward(step: StepOutcome) -> (B,) floats``.

The default, :class:`FormationReward`, is per episode and step (one team reward, every robot gets
it in PettingZoo):

    r = w_progress · (d_before − d_after) − w_formation · e_f · dt − collision · [collided]
        + success · [succeeded]

with d the centroid's distance to the final goal (m), e_f the formation error after the step
(m, SPEC §5) and dt the step (s): about the distance gained, the time-integrated formation error,
and a penalty and a bonus at the two terminal outcomes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from omniform.core.types import ST_COLLISION, ST_SUCCESS


@dataclass
class StepOutcome:
    """What a reward can read about one step of B episodes (arrays are the environment's own:
    read, do not keep or write).

    Attributes:
        centroid_before, centroid: (B, 2) the true centroid before and after the step (m).
        goal: (2,) the final goal of the centroid (m).
        formation_error: (B,) e_f after the step (m).
        status: (B,) outcome codes after the step (``core.types.ST_*``; ``ST_RUNNING`` = 0).
        stepped: (B,) bool, the episodes this step advanced (running before it).
        position, velocity: (B, N, 2) the robots after the step (m, m/s).
        action: (B, N, 2) the commands applied (m/s).
        dt: the step (s).
    """

    centroid_before: np.ndarray
    centroid: np.ndarray
    goal: np.ndarray
    formation_error: np.ndarray
    status: np.ndarray
    stepped: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    action: np.ndarray
    dt: float


RewardFn = Callable[[StepOutcome], np.ndarray]


@njit(cache=True, nogil=True, error_model="numpy")
def _formation_reward(
    before: np.ndarray,
    after: np.ndarray,
    goal: np.ndarray,
    ef: np.ndarray,
    status: np.ndarray,
    stepped: np.ndarray,
    dt: float,
    weights: np.ndarray,
    out: np.ndarray,
) -> None:
    for b in range(out.shape[0]):
        if not stepped[b]:
            out[b] = 0.0
            continue
        d0 = np.sqrt((before[b, 0] - goal[0]) ** 2 + (before[b, 1] - goal[1]) ** 2)
        d1 = np.sqrt((after[b, 0] - goal[0]) ** 2 + (after[b, 1] - goal[1]) ** 2)
        r = weights[0] * (d0 - d1) - weights[1] * ef[b] * dt
        if status[b] == ST_COLLISION:
            r -= weights[2]
        elif status[b] == ST_SUCCESS:
            r += weights[3]
        out[b] = r


class FormationReward:
    """The default reward (module docstring).

    Args:
        progress: w_progress, per metre the centroid gains on the goal; default 1.
        formation: w_formation, per metre-second of formation error; default 1.
        collision: penalty of the step that collides; default 10.
        success: bonus of the step that succeeds; default 10.
    """

    def __init__(
        self, progress: float = 1.0, formation: float = 1.0, collision: float = 10.0, success: float = 10.0
    ) -> None:
        self.weights = np.array([progress, formation, collision, success], dtype=np.float64)
        self._out = np.zeros(0)

    def __call__(self, step: StepOutcome) -> np.ndarray:
        b = step.centroid.shape[0]
        if self._out.shape[0] != b:
            self._out = np.zeros(b)
        _formation_reward(
            step.centroid_before,
            step.centroid,
            step.goal,
            step.formation_error,
            step.status,
            step.stepped,
            step.dt,
            self.weights,
            self._out,
        )
        return self._out

"""B episodes of a scenario driven from outside: the state every learning environment wraps.

:class:`FormationCore` is an :class:`~omniform.simulation.stepper.EpisodeStepper` without a
controller (the commands are the actions) plus what a learner needs on top: each robot's
observation vector (:mod:`omniform.envs.observation`), a reward (:mod:`omniform.envs.reward`) and
the end of each episode. The single, vector and PettingZoo environments are thin views of it
with B = 1, B = ``num_envs`` and B = 1.

Ending: an episode is *terminated* when the scorer ends it with an outcome of its own state
(``success``, ``collision``, ``waypoint``: at the goal with a waypoint missed) and *truncated*
when it is cut short: at the horizon ``sim.t_max`` or when the scorer's stall clock gives up
(``stalled``, no progress for ``success.stall_time``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numba
import numpy as np
from numba import njit

from omniform.api import as_scenario, make_setup
from omniform.config import Scenario
from omniform.control import params as P  # noqa: N812
from omniform.core.registry import entry, make_part
from omniform.core.types import (
    ST_COLLISION,
    ST_RUNNING,
    ST_SUCCESS,
    ST_WAYPOINT,
    STATUS_NAMES,
    Observation,
    Odometry,
)
from omniform.envs.observation import ObservationLayout, build_observations
from omniform.envs.reward import FormationReward, RewardFn, StepOutcome
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.compile import compile_scenario
from omniform.simulation.engine import engine_for
from omniform.simulation.runner import PARALLEL_MIN_EPISODES
from omniform.simulation.stepper import EpisodeStepper, centroids

#: outcomes that end an episode by its own state (terminated); the others cut it short (truncated)
TERMINAL = (ST_SUCCESS, ST_COLLISION, ST_WAYPOINT)


@njit(cache=True, nogil=True, error_model="numpy")
def begin(sc: np.ndarray, stepped: np.ndarray, centroid: np.ndarray, before: np.ndarray) -> bool:
    """Before a step: ``stepped`` (B,) the episodes still running (scores ``sc`` (B, ·)), the
    centroids (B, 2) kept as ``before``; True if any episode runs."""
    anyone = False
    for b in range(sc.shape[0]):
        stepped[b] = sc[b, S.M_STATUS] == ST_RUNNING
        anyone = anyone or stepped[b]
        before[b, 0] = centroid[b, 0]
        before[b, 1] = centroid[b, 1]
    return anyone


@njit(cache=True, nogil=True, error_model="numpy")
def ends(
    sc: np.ndarray,
    stepped: np.ndarray,
    horizon: bool,
    prm: np.ndarray,
    position: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    going: np.ndarray,
    centroid: np.ndarray,
) -> None:
    """How each episode came out of a step, and its centroid (B, 2), in place.

    ``terminated`` (B,): ended by its own state (:data:`TERMINAL`); ``truncated`` (B,): cut short
    (another outcome of the scorer, or the ``horizon`` reached, where the scorer closes the
    episode: ``score_finish``); ``going`` (B,): still running. ``sc`` (B, ·) scores, ``stepped``
    (B,) the episodes the step advanced, ``position`` (B, N, 2).
    """
    centroids(position, centroid)
    for b in range(sc.shape[0]):
        terminated[b] = False
        truncated[b] = False
        going[b] = False
        if not stepped[b]:
            continue
        status = int(sc[b, S.M_STATUS])
        if status == ST_RUNNING:
            if horizon:
                S.score_finish(sc[b], position[b], prm)
                truncated[b] = True
            else:
                going[b] = True
        elif status == ST_SUCCESS or status == ST_COLLISION or status == ST_WAYPOINT:  # noqa: SIM109 (numba)
            terminated[b] = True
        else:
            truncated[b] = True


@njit(cache=True, nogil=True, error_model="numpy")
def copy_commands(action: np.ndarray, out: np.ndarray) -> bool:
    """``action`` (B, N, 2) into ``out`` (float64); False if a value is not finite."""
    for b in range(action.shape[0]):
        for i in range(action.shape[1]):
            for a in range(2):
                x = float(action[b, i, a])
                if not np.isfinite(x):
                    return False
                out[b, i, a] = x
    return True


def outcome_name(code: float) -> str:
    """The outcome of a status code: ``running``, ``success`` or a failure name (``collision``, ...)."""
    c = int(code)
    if c == ST_RUNNING:
        return "running"
    return "success" if c == ST_SUCCESS else str(STATUS_NAMES[c])


class FormationCore:
    """B episodes of ``scenario`` whose robot commands come from outside.

    Args:
        scenario: a :class:`Scenario`, built-in name or YAML path; its ``sensing.mode`` and
            ``backend`` are the parts used (``simulation.engine.engine_for``), its controller only
            gives the ζ law's gains.
        episodes: B.
        overrides: ``"key=value"`` overrides, as ``omniform run --set``.
        reward: ``reward(StepOutcome) -> (B,)``; default :class:`FormationReward`.
        zeta_law: the registered controller whose broadcast ζ the robots observe (eq. 3.9), run on
            the robots' observations beside the outside commands; ``None``: no ζ (zeros). The
            law's own command of the step is :attr:`law_command` (the baseline policy of that name
            reads it instead of computing it again).
        nearest_obstacles: k, the obstacle points in a robot's observation.
        threads: numba threads of the calling thread, set at every :meth:`reset` (numba's setting is
            per thread and lasts); default 1 below ``PARALLEL_MIN_EPISODES`` episodes, where a
            parallel region costs more to start than a step of the batch takes (25 ms instead of
            0.2 ms per step at B = 1 on a loaded 2-core machine), else numba's own count.

    Attributes:
        setup, stepper: the current episodes and their stepper (new at every :meth:`reset`).
        layout: the observation layout; obs: (B, N, F) float32 observations of the current step.
        max_speed: the actuator's speed limit (m/s), the action space's bound of a command component.
        generation: how many resets happened (a policy holding state per episode watches it).
    """

    def __init__(
        self,
        scenario: Scenario | str | Path,
        episodes: int = 1,
        *,
        overrides: tuple[str, ...] | list[str] = (),
        reward: RewardFn | None = None,
        zeta_law: str | None = "reactive",
        nearest_obstacles: int = 4,
        threads: int | None = None,
    ) -> None:
        s = as_scenario(scenario, tuple(overrides))
        if (
            isinstance(nearest_obstacles, bool)
            or not isinstance(nearest_obstacles, int)
            or nearest_obstacles < 0
        ):
            raise ValueError(f"nearest_obstacles must be a whole number >= 0, got {nearest_obstacles!r}")
        if reward is not None and not callable(reward):
            raise ValueError(f"reward must be a callable reward(StepOutcome) -> (B,) array, got {reward!r}")
        self.scenario = s
        self.compiled = compile_scenario(s)
        self.episodes = int(episodes)
        c = self.compiled
        self.robots = int(c.start.shape[0])
        self.parts = engine_for(s)
        if zeta_law is not None:
            entry("controller", zeta_law)  # a clear error now, not at the first reset
        self.zeta_law = zeta_law
        self.reward_fn: RewardFn = reward if reward is not None else FormationReward()
        self.layout = ObservationLayout(int(c.nbr.shape[1]), int(nearest_obstacles))
        self.max_speed = float(s.actuator.max_speed)
        self.dt = float(c.params[P.DT])
        self.goal = np.ascontiguousarray(c.ref_path[-1, :2], dtype=np.float64)  # (x, y[, σ, θ])
        cen = c.desired.mean(axis=0)
        self.slot_goal = np.ascontiguousarray(self.goal[None] + c.desired - cen[None])
        b, n = self.episodes, self.robots
        self.obs = np.zeros((b, n, self.layout.size), dtype=np.float32)
        self._zeta0 = np.zeros((b, n, 2))
        self._zeta = np.zeros((b, n, 2))
        self._omega = np.zeros((b, n))
        self._cen_before = np.zeros((b, 2))
        self._cen = np.zeros((b, 2))
        self._u = np.zeros((b, n, 2))
        self._stepped = np.zeros(b, dtype=np.bool_)
        self._term = np.zeros(b, dtype=np.bool_)
        self._trunc = np.zeros(b, dtype=np.bool_)
        self._going = np.zeros(b, dtype=np.bool_)
        self._dist2 = np.zeros(max(1, c.world.n_obstacles, self.layout.nearest))
        most = int(getattr(numba.config, "NUMBA_NUM_THREADS", 1))
        if threads is None:
            threads = 1 if self.episodes < PARALLEL_MIN_EPISODES else most
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be a whole number >= 1, got {threads!r}")
        self.threads = min(threads, most)
        self.generation = 0
        self.law: Any = None
        self.law_command = np.zeros((b, n, 2))
        self.odometry: Odometry | None = None
        self.observation: Observation | None = None

    # --- episodes --------------------------------------------------------------------------------

    def reset(self, seed: int) -> np.ndarray:
        """New episodes with seeds ``seed .. seed+B−1`` (starts drawn as ``omniform run`` draws
        them); returns the (B, N, F) observations of step 0."""
        numba.set_num_threads(self.threads)
        self.setup = make_setup(self.scenario, self.episodes, seed, compiled=self.compiled)
        self.stepper = EpisodeStepper(self.setup, self.parts[0], None, self.parts[2])
        self.law = None if self.zeta_law is None else make_part("controller", self.zeta_law, self.setup)
        self.generation += 1
        self.obs[:] = 0.0
        st = self.stepper
        centroids(st.plant.position, self._cen)
        sc = st.score
        # one outcome object per episode set: its arrays are the stepper's and the core's buffers
        self._outcome = StepOutcome(
            self._cen_before, self._cen, self.goal, sc[:, S.M_EF_FINAL], sc[:, S.M_STATUS], self._stepped,
            st.plant.position, st.plant.velocity, self._u, self.dt,
        )  # fmt: skip
        self._observe(np.ones(self.episodes, dtype=np.bool_))
        return self.obs

    def step(self, action: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Apply the commands ``action`` (B, N, 2) m/s for one step of every running episode (the
        action space bounds each component at ±``max_speed``; the actuator bounds the speed).

        Returns:
            (observations (B, N, F), rewards (B,), terminated (B,), truncated (B,)); an episode
            that had ended already gets reward 0 and False, False.

        Raises:
            ValueError: the action has the wrong shape, or a value that is not finite.
            RuntimeError: every episode has ended already.
        """
        st = self.stepper
        stepped = self._stepped
        if not begin(st.score, stepped, self._cen, self._cen_before):
            raise RuntimeError("every episode has ended; call reset() first")
        u = self.check_action(action)
        st.act(u, self._omega)
        sc = st.score
        terminated, truncated, going = self._term, self._trunc, self._going
        horizon = st.step_index >= self.compiled.n_steps
        position = st.plant.position
        ends(sc, stepped, horizon, self.compiled.params, position, terminated, truncated, going, self._cen)
        self._observe(going)
        outcome = self._outcome
        reward = self.reward_fn(outcome)
        if not isinstance(reward, np.ndarray) or reward.shape != (self.episodes,):
            reward = np.asarray(reward, dtype=np.float64)
            if reward.shape != (self.episodes,):
                raise ValueError(f"the reward returned shape {reward.shape}, expected ({self.episodes},)")
        return self.obs, reward, terminated, truncated

    def check_action(self, action: Any) -> np.ndarray:
        """The commands as a (B, N, 2) float64 array (for B = 1 an (N, 2) array is taken as the one
        episode's). They are not clipped to the action space: the plant's actuator profile bounds
        the speed at ``max_speed`` whatever the command, as it does for the controllers."""
        try:
            a = np.asarray(action)
            if a.shape != self.action_shape and a.size == self._u.size and a.ndim == 2:
                a = a.reshape(self.action_shape)
            ok = a.shape == self.action_shape and copy_commands(a, self._u)
        except (TypeError, ValueError):
            raise ValueError(
                f"the action must be numbers of shape {self.action_shape}, got {action!r}"
            ) from None
        if not ok:
            if a.shape != self.action_shape:
                raise ValueError(f"the action must have shape {self.action_shape}, got {a.shape}")
            raise ValueError("the action has a value that is not finite (nan or inf)")
        return self._u

    @property
    def action_shape(self) -> tuple[int, int, int]:
        return (self.episodes, self.robots, 2)

    # --- observations ----------------------------------------------------------------------------

    def _observe(self, running: np.ndarray) -> None:
        """Sense the current step, advance the ζ law on it, and write the observations of the
        episodes in ``running`` (the others keep their last ones)."""
        st = self.stepper
        odom, obs = st.observe()
        self.odometry, self.observation = odom, obs
        zeta = self._zeta0
        if self.law is not None:
            # the robots observe the ζ their neighbours broadcast last, before this step's update
            zeta = self._zeta
            np.copyto(zeta, self.law.zeta)
            u, _ = self.law.command(st.step_index, odom, obs, st.centroid(), running)
            self.law_command[:] = u
        build_observations(
            obs.rel, obs.rel_valid, obs.away, obs.away_count, odom.position, odom.velocity, zeta,
            self.compiled.nbr, self.compiled.nbr_cnt, self.slot_goal, self.layout.nearest, running,
            self._dist2, self.obs,
        )  # fmt: skip

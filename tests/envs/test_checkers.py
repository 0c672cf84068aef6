"""The environments pass Gymnasium's and PettingZoo's own checkers."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import omniform.envs
from omniform.envs import FormationEnv

FAST = ["controller.safety.enabled=false", "sim.t_max=3"]


def test_gymnasium_make_builds_the_registered_env_and_it_passes_check_env() -> None:
    env = gymnasium.make(omniform.envs.ENV_ID, scenario="exp2-two-obstacles", overrides=FAST)
    assert isinstance(env.unwrapped, FormationEnv)
    assert env.observation_space.shape == (4, env.unwrapped.core.layout.size)
    assert env.action_space.shape == (4, 2)
    assert env.action_space.high.max() == pytest.approx(0.7)  # exp2's actuator.max_speed
    with pytest.warns(UserWarning, match="infinity"):  # the relative vectors are unbounded, by design
        check_env(env.unwrapped, skip_render_check=True)


def test_make_vec_uses_the_batched_env() -> None:
    envs = gymnasium.make_vec(omniform.envs.ENV_ID, num_envs=3, scenario="exp2-two-obstacles", overrides=FAST)
    obs, _ = envs.reset(seed=4)
    assert type(envs.unwrapped).__name__ == "FormationVectorEnv"
    assert obs.shape == (3, *envs.single_observation_space.shape)
    assert envs.observation_space.contains(obs)
    _, reward, term, trunc, _ = envs.step(np.zeros((3, 4, 2), dtype=np.float32))
    assert reward.shape == term.shape == trunc.shape == (3,)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_pettingzoo_parallel_api_and_seed_tests() -> None:
    env = omniform.envs.parallel_env(scenario="exp2-two-obstacles", overrides=FAST)
    parallel_api_test(env, num_cycles=400)
    parallel_seed_test(lambda: omniform.envs.parallel_env(scenario="exp2-two-obstacles", overrides=FAST))

"""The environments drive the episode stepper as its own controllers do, observe what each robot
senses, and reward and end episodes as documented."""

from __future__ import annotations

import numpy as np
import pytest

import omniform.envs
from omniform.api import as_scenario, make_setup
from omniform.envs import FormationEnv, FormationVectorEnv, StepOutcome, dwa_policy, reactive_policy
from omniform.simulation.stepper import EpisodeStepper

FAST = ["controller.safety.enabled=false"]


def _stepper_positions(controller: str, episodes: int, seed: int, steps: int) -> list[np.ndarray]:
    setup = make_setup(as_scenario("exp2-two-obstacles", FAST), episodes, seed)
    st = EpisodeStepper(setup, "ideal", controller, "batch")
    out = []
    for _ in range(steps):
        st.step()
        out.append(st.plant.position.copy())
    return out


@pytest.mark.parametrize("zeta_law", ["reactive", None])
def test_the_reactive_baseline_drives_the_vector_env_as_the_stepped_engine(zeta_law: str | None) -> None:
    expected = _stepper_positions("reactive", 3, 7, 150)
    envs = FormationVectorEnv(3, "exp2-two-obstacles", overrides=FAST, zeta_law=zeta_law)
    policy = reactive_policy(envs)
    envs.reset(seed=7)
    for k in range(150):
        envs.step(policy())
        np.testing.assert_array_equal(envs.core.stepper.plant.position, expected[k])  # to the last bit


def test_the_dwa_baseline_drives_the_env_as_the_stepped_engine() -> None:
    expected = _stepper_positions("dwa", 1, 3, 40)
    env = FormationEnv("exp2-two-obstacles", overrides=FAST)
    policy = dwa_policy(env)
    env.reset(seed=3)
    for k in range(40):
        env.step(policy())
        np.testing.assert_array_equal(env.core.stepper.plant.position, expected[k])


def test_the_reactive_baseline_reaches_the_goal_and_is_rewarded_for_it() -> None:
    env = FormationEnv("exp2-two-obstacles", overrides=FAST)
    policy = reactive_policy(env)
    obs, info = env.reset(seed=0)
    assert info["outcome"] == "running"
    total = 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
    assert terminated and not truncated and info["outcome"] == "success"
    # progress: the centroid came about 8 m, plus the success bonus, less a small formation cost
    assert 8.0 + 10.0 - 1.0 < total < 8.0 + 10.0 + 0.1


def test_a_robot_observes_its_neighbours_obstacles_velocity_and_goal() -> None:
    env = FormationEnv("exp2-two-obstacles", overrides=FAST, zeta_law=None, nearest_obstacles=2)
    obs, _ = env.reset(seed=1)
    action = np.full((4, 2), 0.2, dtype=np.float32)
    for _ in range(30):
        obs, *_ = env.step(action)
    core = env.core
    p = core.stepper.plant.position[0]
    v = core.stepper.plant.velocity[0]
    f = core.layout.slices()
    # exp2: cycle 0-1-2-3-0, so robot 0's slots are robots 1 and 3; square of side 0.8 around (8, 0)
    np.testing.assert_allclose(obs[0, f["neighbours"]], np.r_[p[1] - p[0], p[3] - p[0]], atol=1e-6)
    np.testing.assert_array_equal(obs[0, f["neighbours_seen"]], [1, 1])
    np.testing.assert_array_equal(obs[0, f["zeta_neighbours"]], np.zeros(4))  # no ζ law
    np.testing.assert_allclose(obs[0, f["velocity"]], v[0], atol=1e-6)
    np.testing.assert_allclose(obs[2, f["goal"]], np.array([8.0 - 0.4, 0.4]) - p[2], atol=1e-5)
    # obstacles: circles at (3, 1) and (5.5, -1), radius 0.3; p_i - q for the closest points, nearest first
    away = []
    for c in (np.array([3.0, 1.0]), np.array([5.5, -1.0])):
        d = p[1] - c
        away.append(d - 0.3 * d / np.linalg.norm(d))
    away.sort(key=np.linalg.norm)
    np.testing.assert_allclose(obs[1, f["obstacles"]], np.concatenate(away), atol=1e-5)
    np.testing.assert_array_equal(obs[1, f["obstacles_seen"]], [1, 1])


def test_the_zeta_law_gives_the_neighbours_broadcast_zeta() -> None:
    env = FormationEnv("exp2-two-obstacles", overrides=FAST)
    policy = reactive_policy(env)
    obs, _ = env.reset(seed=0)
    for _ in range(1200):  # past the first obstacle, where ζ has grown
        zeta_before = env.core.law.zeta[0].copy()
        obs, *_ = env.step(policy(obs))
    f = env.core.layout.slices()
    zeta_seen = env.core._zeta[0]  # what the robots saw this step: the law's ζ before its update
    np.testing.assert_array_equal(obs[0, f["zeta_neighbours"]], np.float32(np.r_[zeta_seen[1], zeta_seen[3]]))
    assert np.abs(zeta_before).max() > 1e-3


def test_the_default_reward_is_progress_minus_formation_error() -> None:
    env = FormationEnv("exp2-two-obstacles", overrides=FAST, zeta_law=None)
    env.reset(seed=2)
    st = env.core.stepper
    before = st.plant.position[0].mean(axis=0)
    _, reward, *_ = env.step(np.full((4, 2), [0.5, 0.0], dtype=np.float32))
    after = st.plant.position[0].mean(axis=0)
    p = st.plant.position[0]
    desired = np.array([[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]])
    edges = [(0, 1), (1, 2), (2, 3), (3, 0)]
    ef = np.sqrt(np.mean([np.sum(((p[j] - p[i]) - (desired[j] - desired[i])) ** 2) for i, j in edges]))
    goal = np.array([8.0, 0.0])
    expected = np.linalg.norm(before - goal) - np.linalg.norm(after - goal) - ef * 0.01
    assert reward == pytest.approx(expected, rel=1e-9)


def test_a_collision_terminates_with_the_penalty_and_the_horizon_truncates() -> None:
    env = FormationEnv("exp2-two-obstacles", overrides=FAST, zeta_law=None)
    env.reset(seed=0)
    toward = np.zeros((4, 2), dtype=np.float32)
    toward[1] = [0.6, 0.25]  # robot 1, from (0.4, 0.4), heads for the circle at (3, 1)
    terminated = truncated = False
    reward = 0.0
    info = {}
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(toward)
    assert terminated and info["outcome"] == "collision"
    assert reward < -9.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(toward)
    env = FormationEnv("exp2-two-obstacles", overrides=[*FAST, "sim.t_max=0.05"], zeta_law=None)
    env.reset(seed=0)
    ends = [env.step(np.zeros((4, 2), dtype=np.float32))[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]


def test_a_custom_reward_is_called_with_the_step() -> None:
    seen: list[StepOutcome] = []

    def reward(step: StepOutcome) -> np.ndarray:
        seen.append(step)
        return -np.hypot(*(step.centroid - step.goal).T)

    env = FormationEnv("exp2-two-obstacles", overrides=FAST, reward=reward)
    env.reset(seed=0)
    _, r, *_ = env.step(np.zeros((4, 2), dtype=np.float32))
    assert r == pytest.approx(-8.0, abs=0.1) and seen[0].dt == pytest.approx(0.01)


def test_bad_input_gets_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"no controller named 'nope'; available: .*reactive"):
        FormationEnv("exp2-two-obstacles", zeta_law="nope")
    with pytest.raises(ValueError, match="reward must be a callable"):
        FormationEnv("exp2-two-obstacles", reward=3)  # type: ignore[arg-type]
    env = FormationEnv("exp2-two-obstacles", overrides=FAST)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((4, 2)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(1, 4, 2\), got \(3, 2\)"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.full((4, 2), np.nan))
    with pytest.raises(ValueError, match="reset_mask"):
        FormationVectorEnv(2, "exp2-two-obstacles").reset(options={"reset_mask": np.array([True, False])})
    with pytest.raises(ValueError, match="num_envs"):
        FormationVectorEnv(0, "exp2-two-obstacles")


def test_each_pettingzoo_agent_sees_its_row_of_the_single_env() -> None:
    single = FormationEnv("exp2-two-obstacles", overrides=FAST)
    agents = omniform.envs.parallel_env(scenario="exp2-two-obstacles", overrides=FAST)
    obs, _ = single.reset(seed=5)
    per_agent, _ = agents.reset(seed=5)
    assert agents.agents == ["robot_0", "robot_1", "robot_2", "robot_3"]
    policy = reactive_policy(agents)
    a = policy()
    assert set(a) == set(agents.agents) and a["robot_0"].shape == (2,)
    per_agent, rewards, *_ = agents.step(a)
    obs, reward, *_ = single.step(reactive_policy(single)())
    for i in range(4):
        np.testing.assert_array_equal(per_agent[f"robot_{i}"], obs[i])
        assert rewards[f"robot_{i}"] == reward

"""Gymnasium: `omniform/Formation-v0`, the reactive baseline policy on one episode, and a batch of
1000 episodes stepped at once by the vector environment.

    .venv/bin/python examples/07_gymnasium/run.py
"""

import gymnasium
import numpy as np

import omniform.envs  # registers omniform/Formation-v0

fast = ["controller.safety.enabled=false"]
env = gymnasium.make("omniform/Formation-v0", scenario="exp2-two-obstacles", overrides=fast)
policy = omniform.envs.reactive_policy(env)
obs, info = env.reset(seed=0)
total, steps = 0.0, 0
while True:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    total += reward
    steps += 1
    if terminated or truncated:
        break
print(f"one episode: {info['outcome']} after {info['t']:.1f} s, return {total:.2f}")
assert info["outcome"] == "success"

# random commands on a batch: every episode ends (here mostly by collision) by sim.t_max
envs = gymnasium.make_vec("omniform/Formation-v0", num_envs=1000, scenario="exp2-two-obstacles",
                          overrides=[*fast, "sim.t_max=5"])  # fmt: skip
obs, _ = envs.reset(seed=0)
envs.action_space.seed(0)
ended = np.zeros(1000, dtype=bool)
while not envs.unwrapped.done:
    obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
    ended |= terminated | truncated
print(f"1000 episodes of random commands: {ended.sum()} ended, obs {obs.shape}")
assert ended.all()

"""PettingZoo: one agent per robot (`robot_0` .. `robot_3`), each with its own observation and
command, driven here by the reactive baseline policy.

    .venv/bin/python examples/08_pettingzoo/run.py
"""

import omniform.envs

env = omniform.envs.parallel_env(scenario="exp2-two-obstacles", overrides=["controller.safety.enabled=false"])
policy = omniform.envs.reactive_policy(env)
observations, infos = env.reset(seed=1)
print("agents:", env.agents, "observation of one:", env.observation_space("robot_0").shape)
returns = dict.fromkeys(env.agents, 0.0)
while env.agents:
    actions = policy(observations)  # {agent: (2,) command}
    observations, rewards, terminations, truncations, infos = env.step(actions)
    for agent, r in rewards.items():
        returns[agent] += r
    last = infos
print("outcome:", next(iter(last.values()))["outcome"], "team return:", round(returns["robot_0"], 2))
assert next(iter(last.values()))["outcome"] == "success"

"""The Python API: run a Monte-Carlo batch and read its records, then step episodes yourself.

    .venv/bin/python examples/06_python_api/run.py
"""

import numpy as np

import omniform

# a batch, as `omniform run exp2-two-obstacles -n 8 --seed 0 --json` (the same records and summary)
result = omniform.run("exp2-two-obstacles", episodes=8, seed=0, overrides=["controller.safety.enabled=false"])
times = [ep.time_to_goal for ep in result.episodes if ep.success]
print(f"{result.scenario.name}: {result.success_rate:.0%} succeeded, mean time {np.mean(times):.1f} s")
print("Wilson 95 % interval:", result.summary["success_interval"])
assert result.success_rate == 1.0

# the episode stepper: the same loop, one step at a time (here 4 episodes with the reactive law)
setup = omniform.make_setup(result.scenario, episodes=4, seed=0)
stepper = omniform.EpisodeStepper(setup, "ideal", "reactive", "batch")
while not stepper.done and stepper.t < 5.0:
    stepper.step()
odometry, observation = stepper.observe()
print(f"after {stepper.t:.2f} s robot 0 of episode 0 is at {odometry.position[0, 0].round(3)}")
assert odometry.position[0, 0, 0] > 0.4 + 0.5  # from x = 0.4 on toward the goal at x = 8

"""Fixed-seed rollouts of the environments, stored once (``python -m tests.envs.rollout``) and
compared bit for bit by ``test_rollout_reference.py``: a speed-up of the environments' Python
layer must leave every observation, reward, ending and ``info`` as it was.

Cases: the single environment driven by random commands (some beyond the speed limit) for 300
steps or to its end, the single environment under the reactive baseline with the ζ law and the
safety filter on (300 steps), and the vector environment (B = 3) under the reactive baseline to
the end (its observations every ``EVERY``-th step).

Regenerated 2026-12-24 after the safety filter's one-polygon shortcut (the QP's minimiser computed
in O(K) where one polygon decides it): the reactive case's ``info`` moved by at most 8e-14 and its
``reward`` by 6e-15, every other array unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from omniform.envs import FormationEnv, FormationVectorEnv, reactive_policy

DATA = Path(__file__).resolve().parent / "data" / "rollout.npz"
SCENARIO = "exp2-two-obstacles"
FAST = ["controller.safety.enabled=false"]
EVERY = 40  # the vector case's observations stored: every EVERY-th step (the file stays small)
OUTCOMES = ("running", "success", "collision", "waypoint", "stalled", "timeout")


def _single(env: FormationEnv, seed: int, act: object, steps: int) -> dict[str, np.ndarray]:
    obs, info = env.reset(seed=seed)
    rows = [obs]
    rewards, ends, infos = [], [], [[0.0, info["t"], info["formation_error"]]]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(act(obs))  # type: ignore[operator]
        assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
        rows.append(obs)
        rewards.append(reward)
        ends.append([terminated, truncated])
        infos.append([float(OUTCOMES.index(info["outcome"])), info["t"], info["formation_error"]])
        if terminated or truncated:
            break
    return {
        "obs": np.array(rows),
        "reward": np.array(rewards),
        "ends": np.array(ends),
        "info": np.array(infos),
    }


def capture() -> dict[str, np.ndarray]:
    """Every case's arrays, keyed ``case/field``."""
    out: dict[str, np.ndarray] = {}
    rng = np.random.default_rng(11)
    env = FormationEnv(SCENARIO, overrides=FAST)
    speed = env.core.max_speed
    for k, v in _single(env, 5, lambda _o: rng.uniform(-1.5 * speed, 1.5 * speed, (4, 2)), 300).items():
        out[f"random/{k}"] = v
    env = FormationEnv(SCENARIO)
    policy = reactive_policy(env)
    for k, v in _single(env, 2, policy, 300).items():
        out[f"reactive/{k}"] = v
    envs = FormationVectorEnv(3, SCENARIO, overrides=FAST)
    vpolicy = reactive_policy(envs)
    obs, _ = envs.reset(seed=7)
    rows, rewards, ends, outcomes = [obs], [], [], []
    while not envs.done:
        obs, reward, terminated, truncated, info = envs.step(vpolicy())
        rows.append(obs)
        rewards.append(reward)
        ends.append(np.stack([terminated, truncated]))
        outcomes.append(np.where(info["_outcome"], info["outcome"], -1) if info else np.full(3, -1))
    out["vector/obs"] = np.array(rows[::EVERY])
    out["vector/reward"] = np.array(rewards)
    out["vector/ends"] = np.array(ends)
    out["vector/outcome"] = np.array(outcomes)
    return out


if __name__ == "__main__":
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **capture())

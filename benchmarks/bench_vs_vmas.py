"""omniform's batch engine against VMAS, the nearest peer, on the same Monte-Carlo in the same run.

The workload is the thesis' numerical example as a VMAS user would write it: 4 holonomic agents,
2 circular obstacles, the goal at the origin, start noise SD 1 m, dt = 10 ms, 300 steps (3 s), and
the thesis' reactive law (formation term, PID group term on the centroid, obstacle push diffused
through ζ, 0.7 m/s cap on the velocity vector) as a heuristic policy on batched torch tensors; the
agents are velocity-driven (force = m (v_cmd - v) / dt, no drag), so the policy's command is the
velocity, as in omniform. omniform runs the same scenario (``thesis-numerical`` with
``controller.variant: thesis``, ``sim.dt: 0.01``, ``sim.t_max: 3``) through ``run_batch``; its
wall time includes the set-up of every call, VMAS's includes the policy and ``env.step`` (not
``make_env``/``reset``). An agent-step is one robot advanced by one step.

Both sides are checked to simulate the same thing: the noise-free episode's positions at 3 s of
the two are printed (they agree to the tolerance shown; VMAS adds its collision forces, which stay
zero here as no body touches another).

Needs the optional ``bench`` extra (VMAS and a CPU build of torch, not installed by ``make test``):
    pip install -e ".[bench]"      # torch's CPU wheel: add --extra-index-url for the CPU index
Usage: python benchmarks/bench_vs_vmas.py [--batches 1 10 100 1000 10000] [--threads 2] [--repeat 2]
       [--pairs 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from omniform.config import Scenario, load_scenario
from omniform.simulation.engine import run_batch

STEPS = 300
OVERRIDES = [
    "controller.variant=thesis",
    "sim.dt=0.01",
    "sim.t_max=3",
    "sim.log_every=1000",
    "robots.start_noise_sd=1.0",
]


def omniform_rate(scenario: Scenario, batch: int, repeat: int) -> float:
    """Best agent-steps/s of ``run_batch`` over ``repeat`` runs of ``batch`` episodes."""
    dt = scenario.sim.dt
    best = 0.0
    for r in range(repeat):
        t0 = time.perf_counter()
        out = run_batch(scenario, episodes=batch, seed=1000 * r, log_episodes=())
        wall = time.perf_counter() - t0
        steps = sum(round(x.end_time / dt) for x in out.results) * scenario.n_robots
        best = max(best, steps / wall)
    return best


def vmas_env(scenario: Scenario, batch: int, seed: int, noise: float = 1.0):
    """A VMAS environment of the scenario's world: agents at the start (+ noise x its SD), obstacles."""
    import torch
    from vmas import make_env
    from vmas.simulator.core import Agent, Landmark, Sphere, World
    from vmas.simulator.scenario import BaseScenario

    start = torch.tensor(np.asarray(scenario.robots.start, dtype=float), dtype=torch.float64)
    sd = noise * float(scenario.robots.start_noise_sd)
    circles = [(o.circle.center, o.circle.radius) for o in scenario.world.obstacles]
    dt = float(scenario.sim.dt)

    class Formation(BaseScenario):  # type: ignore[misc]
        def make_world(self, batch_dim: int, device: torch.device, **kwargs: object) -> World:
            world = World(batch_dim, device, dt=dt, substeps=1, drag=0.0)
            for i in range(len(start)):
                world.add_agent(Agent(name=f"robot_{i}", shape=Sphere(0.05), u_range=1e4))
            for k, (_c, r) in enumerate(circles):
                world.add_landmark(Landmark(name=f"obstacle_{k}", shape=Sphere(float(r)), collide=True))
            return world

        def reset_world_at(self, env_index: int | None = None) -> None:
            for i, agent in enumerate(self.world.agents):
                noise = sd * torch.randn(self.world.batch_dim, 2, device=self.world.device)
                pos = start[i].to(self.world.device, torch.float32) + noise
                agent.set_pos(pos, batch_index=env_index)
                agent.set_vel(torch.zeros_like(pos), batch_index=env_index)
            for k, (c, _r) in enumerate(circles):
                centre = torch.tensor(c, dtype=torch.float32, device=self.world.device)
                self.world.landmarks[k].set_pos(centre.expand(self.world.batch_dim, 2), batch_index=env_index)

        def observation(self, agent: Agent) -> torch.Tensor:
            return torch.cat([agent.state.pos, agent.state.vel], dim=-1)

        def reward(self, agent: Agent) -> torch.Tensor:
            return torch.zeros(self.world.batch_dim, device=self.world.device)

    return make_env(Formation(), num_envs=batch, device="cpu", continuous_actions=True, seed=seed)


class ThesisPolicy:
    """The thesis' reactive law on (B, N, 2) tensors: formation + PID group term + diffused push."""

    def __init__(self, scenario: Scenario, batch: int) -> None:
        import torch

        g = scenario.controller.gains
        self.torch = torch
        self.c_f, self.c_p, self.c_i = float(g.c_f), float(g.c_p), float(g.c_i)
        self.c_a, self.c_z = float(g.c_alpha), float(g.c_zeta)
        self.r_safe = float(scenario.controller.safe_distance)
        self.vmax, self.dt = float(scenario.actuator.max_speed), float(scenario.sim.dt)
        n = scenario.n_robots
        lap = np.zeros((n, n))
        for i, j in scenario.formation.edge_array():
            lap[i, j] = lap[j, i] = -1.0
        np.fill_diagonal(lap, -lap.sum(axis=1))
        self.lap = torch.tensor(lap, dtype=torch.float32)
        d = torch.tensor(np.asarray(scenario.formation.positions, dtype=float), dtype=torch.float32)
        self.lap_d = self.lap @ d  # (N, 2): Σ_j (d_i - d_j)
        self.centres = torch.tensor([o.circle.center for o in scenario.world.obstacles], dtype=torch.float32)
        self.radii = torch.tensor([o.circle.radius for o in scenario.world.obstacles], dtype=torch.float32)
        self.goal = torch.tensor(scenario.goal.final_goal, dtype=torch.float32)
        self.zeta = torch.zeros(batch, n, 2)
        self.gamma = torch.zeros(batch, 2)

    def __call__(self, obs: list) -> list:
        """Velocity commands (list of N (B, 2) tensors) from the agents' (B, 4) observations."""
        torch = self.torch
        p = torch.stack([o[:, :2] for o in obs], dim=1)  # (B, N, 2)
        e = p.mean(dim=1) - self.goal  # (B, 2) centroid error
        u_f = -self.c_f * (torch.einsum("ij,bjd->bid", self.lap, p) - self.lap_d)
        rel = p[:, :, None, :] - self.centres  # (B, N, K, 2)
        dist = rel.norm(dim=-1, keepdim=True)
        w = rel * (1.0 - self.radii[:, None] / dist)  # from the closest boundary point
        wn2 = (w * w).sum(dim=-1, keepdim=True)
        push = torch.where(wn2 <= self.r_safe**2, self.c_a * w / wn2, torch.zeros_like(w)).sum(dim=2)
        u = u_f - self.c_p * e[:, None, :] + self.c_i * self.gamma[:, None, :] + self.zeta
        s = u.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        v = u * torch.clamp(self.vmax / s, max=1.0)
        diffusion = -self.c_z * torch.einsum("ij,bjd->bid", self.lap, self.zeta)
        self.zeta = self.zeta + self.dt * (diffusion + push)
        self.gamma = self.gamma - self.dt * e
        return [v[:, i, :] for i in range(v.shape[1])]


def vmas_run(
    scenario: Scenario, batch: int, seed: int, noisy: bool = True, steps: int = STEPS
) -> tuple[float, np.ndarray]:
    """(agent-steps/s, final (B, N, 2) positions) of ``steps`` steps of the policy in VMAS."""
    env = vmas_env(scenario, batch, seed, 1.0 if noisy else 0.0)
    obs = env.reset()
    policy = ThesisPolicy(scenario, batch)
    mass = 1.0
    t0 = time.perf_counter()
    for _ in range(steps):
        v_cmd = policy(obs)
        actions = [mass * (vc - o[:, 2:]) / policy.dt for vc, o in zip(v_cmd, obs, strict=True)]
        obs, _rew, _done, _info = env.step(actions)
    wall = time.perf_counter() - t0
    final = np.stack([o[:, :2].numpy() for o in obs], axis=1)
    return batch * scenario.n_robots * steps / wall, final


def agreement(scenario: Scenario) -> float:
    """Largest distance (m) between omniform's and VMAS's noise-free positions at omniform's last
    logged sample (of the STEPS-step episode)."""
    quiet = load_scenario("thesis-numerical", [*OVERRIDES, "robots.start_noise_sd=0", "sim.log_every=1"])
    traj = run_batch(quiet, episodes=1, log_episodes=(0,)).trajectories[0]
    steps = round(float(traj.t[-1]) / quiet.sim.dt)
    _rate, final = vmas_run(scenario, 1, 0, noisy=False, steps=steps)
    return float(np.abs(traj.positions[-1] - final[0]).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 10, 100, 1000, 10000])
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="numba and torch threads")
    ap.add_argument("--repeat", type=int, default=2, help="omniform runs per batch size (best kept)")
    ap.add_argument(
        "--pairs",
        type=int,
        default=1,
        help="omniform/VMAS measurements alternated per batch size; the median ratio and the range are "
        "printed (a shared machine's load drifts within a run: alternate to compare like with like)",
    )
    args = ap.parse_args()
    try:
        import torch
        import vmas
    except ImportError as exc:
        need = "bench_vs_vmas needs the optional 'bench' extra (pip install -e '.[bench]')"
        raise SystemExit(f"{need}: {exc}") from None
    import numba

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    torch.set_num_threads(args.threads)
    scenario = load_scenario("thesis-numerical", OVERRIDES)
    run_batch(scenario, episodes=2, log_episodes=())  # compile / load the cached kernel
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, load "
        f"{os.getloadavg()[0]:.1f}; VMAS {vmas.__version__}, torch {torch.__version__} "
        f"({args.threads} threads), "
        f"numba {numba.__version__} ({numba.get_num_threads()} threads)"
    )
    print(
        f"same simulation: the noise-free episode's positions at 3 s differ by at most "
        f"{agreement(scenario):.2e} m (VMAS computes in float32)"
    )
    if args.repeat < 1 or args.pairs < 1:
        raise SystemExit("--repeat and --pairs must be at least 1")
    print("| B | omniform (M agent-steps/s) | VMAS (M agent-steps/s) | ratio (median) | ratio range |")
    print("| --- | --- | --- | --- | --- |")
    for b in args.batches:
        ours, theirs = [], []
        for _ in range(args.pairs):
            ours.append(omniform_rate(scenario, b, args.repeat))
            theirs.append(vmas_run(scenario, b, seed=b)[0])
        ratios = np.asarray(ours) / np.asarray(theirs)
        print(
            f"| {b} | {np.median(ours) / 1e6:.4g} | {np.median(theirs) / 1e6:.4g} | "
            f"{np.median(ratios):.1f}x | {ratios.min():.1f}-{ratios.max():.1f}x |",
            flush=True,
        )


if __name__ == "__main__":
    main()

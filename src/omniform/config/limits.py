"""Upper bounds on every size and rate a scenario or sweep file can ask for.

Each bound is derived from the physics of the model or from what one run can do on one machine;
docs/scenarios.md ("Limits") lists them with their reasons. A value beyond a bound is refused at
validation, with the field's path, before anything is allocated or run. Memory that depends on
the machine (the episodes of one run, moving obstacles over a long horizon) is checked against the
memory actually available just before it is allocated (``omniform.simulation.budget``).
"""

from __future__ import annotations

#: Simulation steps of one episode, ``ceil(sim.t_max / sim.dt)``, and MuJoCo physics steps,
#: ``sim.t_max / mujoco.timestep``. The fused kernel takes ≈ 10 µs per step for 4 robots on one
#: core, so 10^7 steps is ≈ 100 s per episode (the stepped engines are 10-100 × slower).
MAX_STEPS = 10**7

#: Episodes of one run (``sim.episodes``, ``--episodes``) and of one sweep cell or chunk. One
#: episode's results take ≈ 2.5 kB, so 10^7 episodes are ≈ 25 GB: more than one machine holds.
MAX_EPISODES = 10**7

#: Seeds (``sim.seed``, ``sensing.lidar.noise_seed``, a sweep's ``seed.base``): seed + episode
#: index must fit the results store's 64-bit integers (2^63 - 1) with room for every cell.
MAX_SEED = 2**62

#: Robots of one scenario: the start and formation checks compare every pair, and the default
#: complete graph has N (N - 1) / 2 edges (499,500 at this bound).
MAX_ROBOTS = 1000

#: MuJoCo physics steps per simulation step, ``sim.dt / mujoco.timestep``: the velocity servo's
#: time constant (body_mass / servo_gain, 0.02 s by default) is resolved by 4 steps at the default
#: 0.005 s; 1000 substeps resolve a servo 250 × faster than the default one.
MAX_SUBSTEPS = 1000

#: Largest video frame side (px): 4096 x 4096 RGB is 48 MB per frame in the offscreen buffer,
#: and the encoder holds several; larger buffers exceed what EGL/OSMesa drivers allocate.
MAX_VIDEO_SIDE = 4096

#: Cells of the global planning grid (existing bound): 2.5e7 cells are 200 MB per float64 layer,
#: and the planner holds a few layers per planner (one per episode in lidar mode).
MAX_PLAN_CELLS = 2.5e7

#: Cells per side of the DWA local costmap: each robot holds three m x m layers (17 bytes per
#: cell), 17 MB at this bound, for every robot of every episode of the batch.
MAX_COSTMAP_SIDE = 1000

#: DWA velocity samples per decision, n_vx * n_vy * n_omega (default 1000, of which ≈ 630 kept).
MAX_DWA_SAMPLES = 100_000

#: Rollout steps per DWA decision over all samples, n_samples * horizon (default 20,000): each is a
#: costmap lookup, so 10^6 is ≈ 10 ms per robot and decision, 10 decisions per simulated second.
MAX_DWA_WORK = 10**6

#: Decisions a DWA robot remembers obstacle points for, ``obstacle_memory / period`` (default 10).
MAX_DWA_MEMORY_FRAMES = 1000

#: Draws of a random obstacle field (``max_attempts``): each draw is tested against the circles
#: near it, ≈ 2 µs, so 10^6 draws take a few seconds at validation.
MAX_RANDOM_ATTEMPTS = 10**6

#: Circles of a random obstacle field (``count``).
MAX_RANDOM_COUNT = 10_000

#: Redraws of a noisy start per episode (``robots.max_start_redraws``); each is a vectorized
#: feasibility test of ≈ 20 µs, so 10^5 redraws is ≈ 2 s for an episode whose start cannot fit.
MAX_START_REDRAWS = 100_000

#: Cells of one sweep (the product of its grid's list lengths): every cell's scenario is resolved
#: and validated before anything runs, ≈ 40 ms each, so 10^4 cells take ≈ 7 minutes.
MAX_SWEEP_CELLS = 10_000

#: Nesting levels of a YAML document (a scenario is at most 6 deep); libyaml stops at 1000.
MAX_YAML_DEPTH = 100

#: Nodes that YAML aliases may add to a document beyond the nodes written in it (the expanded
#: document of a "billion laughs" alias bomb is exponential in its size).
MAX_ALIAS_NODES = 1_000_000

"""The memory a run needs, estimated before it is allocated and checked against the machine.

The scenario's own bounds (``omniform.config.limits``) keep every size finite; what is left depends
on the machine: how many episodes one call runs, how long a horizon moving obstacles are tabulated
for, how many trajectories are logged. :func:`check_run` adds up the large arrays of a
``run_batch`` call and refuses it, with the estimate and what to change, when it exceeds the memory
available, instead of letting numpy fail half way (or the system kill the process).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from omniform.config import Scenario
from omniform.control.dwa.costmap import costmap_cells

#: Bytes one episode's results take in memory (the ``EpisodeResult`` and its rows of the
#: per-episode arrays; measured ≈ 1 kB held and 2.3 kB at the peak for 4 robots), per robot.
EPISODE_BYTES_PER_ROBOT = 700
#: Logged floats per robot and log row (positions, velocities, commands, zeta, yaw), and per row.
LOG_FLOATS_PER_ROBOT = 9
LOG_FLOATS_PER_ROW = 2
#: A logged trajectory is copied once more into its ``Trajectory`` (plus wheel speeds).
LOG_COPIES = 2.5
#: Bytes per cell of a DWA robot's three costmap layers (two float64, one bool).
COSTMAP_BYTES_PER_CELL = 17
#: Share of the available memory a run may plan to use (the rest is the interpreter, numba, the
#: other processes' growth).
USABLE_SHARE = 0.8


class MemoryBudgetError(ValueError):
    """A run that needs more memory than the machine has; the message has the estimate."""


def available_bytes() -> int | None:
    """Memory available to a new allocation now (bytes): ``MemAvailable`` on Linux, else the free
    physical pages; ``None`` where neither is known (the check is then skipped)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def run_needs(scenario: Scenario, episodes: int, logged: int) -> list[tuple[str, float, str]]:
    """``(what, bytes, what to change)`` of the large allocations of ``run_batch``.

    Args:
        scenario: the validated scenario.
        episodes: episodes of the call (B).
        logged: how many of them log their trajectory.
    """
    s = scenario
    n = s.n_robots
    steps = s.sim.n_steps
    out: list[tuple[str, float, str]] = [
        (
            "episode results",
            float(episodes) * n * EPISODE_BYTES_PER_ROBOT,
            "fewer --episodes (or sim.episodes)",
        ),
    ]
    moving = sum(1 for o in s.world.obstacles if o.is_moving)
    if s.world.obstacles:
        # offsets of every obstacle at every step; only moving ones are written (the rest stay
        # untouched zero pages), but the table is one allocation of that size
        per = 16.0 * len(s.world.obstacles) * (steps + 1)
        what = f"obstacle offsets over {steps} steps" + (f" ({moving} moving)" if moving else "")
        out.append((what, per, "a shorter sim.t_max or a larger sim.dt"))
    if logged:
        rows = steps // int(s.sim.log_every) + 1
        per_log = 8.0 * rows * (n * LOG_FLOATS_PER_ROBOT + LOG_FLOATS_PER_ROW) * LOG_COPIES
        out.append(
            (
                f"{logged} logged trajectories",
                logged * per_log,
                "a larger sim.log_every or fewer logged episodes",
            )
        )
    if s.controller.type == "dwa":
        m = costmap_cells(float(s.controller.dwa.costmap_size), float(s.controller.dwa.costmap_resolution))
        out.append(
            (
                f"DWA costmaps ({m} x {m} cells per robot)",
                float(episodes) * n * m * m * COSTMAP_BYTES_PER_CELL,
                "fewer episodes per run, or a coarser controller.dwa.costmap_resolution",
            )
        )
    return out


def check_run(scenario: Scenario, episodes: int, logged: Sequence[int]) -> None:
    """Refuse a ``run_batch`` call whose large arrays exceed the memory available.

    Raises:
        MemoryBudgetError: with the estimate per item and what to change.
    """
    needs = run_needs(scenario, episodes, len(logged))
    total = sum(b for _, b, _ in needs)
    avail = available_bytes()
    if avail is None or total <= USABLE_SHARE * avail:
        return
    big = sorted(needs, key=lambda x: -x[1])
    parts = ", ".join(f"{what} {_gb(b)}" for what, b, _ in big if b >= 0.01 * total)
    raise MemoryBudgetError(
        f"this run needs about {_gb(total)} of memory ({parts}) but {_gb(avail)} are available: {big[0][2]}"
    )

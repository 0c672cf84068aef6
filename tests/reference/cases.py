"""The reference-trajectory cases: every built-in scenario in every engine, on a short horizon.

``capture.py`` ran these at commit 561e51e (before the one-law-one-loop redesign, issue #8) and
stored the outcome of each in ``data/<case>.npz``; ``tests/test_reference_trajectories.py`` runs
them again and asserts the same trajectories (bit for bit where the law did not change).
A case is (name, scenario, overrides, engine, episodes); every case logs all its episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

BUILTINS = (
    "thesis-numerical",
    "hexagon-field",
    "moving-crossing",
    "wall-gap",
    "exp1-square",
    "exp2-two-obstacles",
    "exp3-corridor",
    "exp4-narrow-corridor",
    "doorway",
    "crossing",
    "dense",
    "u-trap",
    "maze",
)
HORIZON = "sim.t_max=25"
SEED = 7
#: the stored outcomes predate the safety filter (on by default since issue 13): the cases run the
#: laws without it, so they still prove every law unchanged bit for bit; the filter's own effect is
#: measured in docs/safety.md
SAFETY_OFF = "controller.safety.enabled=false"
#: MuJoCo cases: the formation gain as given, without the plant-lag bound (control.gains.lag_gain)
NO_LAG = "controller.fixes.lag_gain=0"

#: Built-ins changed on purpose since the capture, with the overrides that load them as they were
#: then: thesis-numerical became the thesis' numerical example as the thesis ran it (issue 18: goal
#: at the origin, no acceleration limit, deadzone or minimum speed, 1 ms steps, no stall stop);
#: planning became ``auto`` by default (issue 14), which engages the planner where the straight line
#: is blocked for the formation footprint: these four ran without it at the capture (the planned
#: reference of auto equals ``enabled: true``'s, tests/planning/test_engage.py).
NO_PLANNER = ("planning.enabled=false",)
PINNED: dict[str, tuple[str, ...]] = {
    "doorway": NO_PLANNER,
    "hexagon-field": NO_PLANNER,
    "u-trap": NO_PLANNER,
    "maze": NO_PLANNER,
    "thesis-numerical": (
        "goal.position=[-1, -1]",
        "actuator.max_accel=1.0",
        "actuator.deadzone=0.03",
        "actuator.min_speed=0.1",
        "sim.dt=0.01",
        "sim.log_every=10",
        "success.stall_time=30",
    ),
}


@dataclass(frozen=True)
class Case:
    name: str
    scenario: str
    overrides: tuple[str, ...]
    engine: str
    episodes: int


def _cases() -> list[Case]:
    out: list[Case] = []
    for sc in BUILTINS:
        out.append(Case(f"{sc}-kernel", sc, (HORIZON,), "kernel", 3))
        out.append(Case(f"{sc}-lidar", sc, (HORIZON, "sensing.mode=lidar"), "stepper", 2))
        out.append(Case(f"{sc}-dwa", sc, (HORIZON, "controller.type=dwa"), "stepper", 2))
    for sc in ("exp2-two-obstacles", "hexagon-field", "exp3-corridor"):
        out.append(
            Case(f"{sc}-dwa-lidar", sc, (HORIZON, "controller.type=dwa", "sensing.mode=lidar"), "stepper", 1)
        )
    tn = ("thesis-numerical", (HORIZON, "robots.start_noise_sd=1"))
    for extra in (
        ("controller.variant=thesis",),
        ("controller.centroid=consensus",),
        ("controller.centroid=coordinator",),
        ("controller.centroid=local",),
    ):
        tag = extra[0].split("=")[1]
        out.append(Case(f"thesis-numerical-{tag}", tn[0], (*tn[1], *extra), "kernel", 3))
        out.append(Case(f"thesis-numerical-{tag}-stepper", tn[0], (*tn[1], *extra), "stepper", 2))
    out.append(
        Case("thesis-numerical-lidar-noise", "thesis-numerical", (HORIZON, "robots.start_noise_sd=0.3",
             "sensing.mode=lidar"), "stepper", 2)
    )
    # MuJoCo with the gain as given (controller.fixes.lag_gain 0): the stored trajectories predate the
    # plant-lag bound of control.gains, and so keep guarding the engine
    for sc in ("exp1-square", "exp2-two-obstacles"):
        out.append(Case(f"{sc}-mujoco", sc, ("sim.t_max=6", "backend=mujoco", NO_LAG), "stepper", 1))
        dwa = ("sim.t_max=6", "backend=mujoco", "controller.type=dwa", NO_LAG)
        out.append(Case(f"{sc}-mujoco-dwa", sc, dwa, "stepper", 1))
    out.append(Case("exp2-two-obstacles-mujoco-lidar", "exp2-two-obstacles",
                    ("sim.t_max=6", "backend=mujoco", "sensing.mode=lidar", NO_LAG), "stepper", 1))
    return [Case(c.name, c.scenario, (*c.overrides, SAFETY_OFF), c.engine, c.episodes) for c in out]


def _pinned(case: Case) -> Case:
    """The case with the overrides that load its scenario as it was at the capture."""
    extra = PINNED.get(case.scenario, ())
    return Case(case.name, case.scenario, (*extra, *case.overrides), case.engine, case.episodes)


CASES = [_pinned(c) for c in _cases()]


def with_horizon(case: Case, t_max: float) -> Case:
    """The case run for ``t_max`` seconds instead (its trajectories are a prefix of the stored ones)."""
    keep = tuple(o for o in case.overrides if not o.startswith("sim.t_max="))
    return Case(case.name, case.scenario, (*keep, f"sim.t_max={t_max:g}"), case.engine, case.episodes)

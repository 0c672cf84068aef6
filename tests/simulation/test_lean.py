"""The fused kernel's lean path (``simulation.lean``) against the general kernel: on every kind of
world it serves, the same results and trajectories bit for bit; every run that needs more than it
does goes to the general kernel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from omniform.config import load_scenario, scenario_from_dict
from omniform.simulation import lean as L  # noqa: N812
from omniform.simulation.engine import run_batch

NO_FILTER = "controller.safety.enabled=false"

THESIS = "controller.variant=thesis"

#: worlds × law settings, each exercising a part of the step and between them every outcome: the
#: benchmark's thesis-variant Monte-Carlo (point robots, the coordinator; timeouts at its 3 s) and
#: the same run to its end (trapped), consensus and local centroid estimates, walls (the crossing
#: test) with the thesis law (collisions) and the default one (bodies, teammate avoidance, a
#: waypoint goal on a polyline reference), a stalling gap, the tangential push, moving obstacles
#: a squeezing formation's reference (scale and rotation) and the planner taking over (the
#: takeover's return and resumption in the middle of an episode)
CASES = {
    "the benchmark's Monte-Carlo": (
        "thesis-numerical", [THESIS, "sim.dt=0.01", "sim.t_max=3", "robots.start_noise_sd=1.0"]
    ),
    "thesis variant, trapped": ("thesis-numerical", [THESIS, "robots.start_noise_sd=1.0"]),
    "consensus centroid": ("thesis-numerical", [NO_FILTER, "controller.centroid=consensus"]),
    "thesis law through walls": ("doorway", [THESIS]),
    "walls, waypoints, bodies": ("doorway", [NO_FILTER]),
    "stalled in a gap": ("wall-gap", [THESIS, "planning.enabled=false"]),
    "local centroid, circles field": ("dense", [NO_FILTER, "controller.centroid=local"]),
    "tangential push": ("exp2-two-obstacles", [NO_FILTER, "controller.fixes.tangential=0.4"]),
    "moving obstacles": ("moving-crossing", [NO_FILTER, "planning.enabled=false"]),
    "squeezed formation": ("narrow-gate", [NO_FILTER]),
    "the planner takes over three times": ("closing-door", [THESIS, "planning.takeover=0.5"]),
    "two takeovers, the first at an odd step": ("wall-gap", [THESIS, "planning.takeover=2"]),
}


def _ring(n: int, r: float) -> list[list[float]]:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return [[float(r * np.cos(t)), float(r * np.sin(t))] for t in a]


#: the edges of what it serves: no obstacle at all (K = 0), and the largest team (32 robots in a
#: ring of bodies around a circle in their way)
EDGES = {
    "two robots, no obstacle": {
        "robots": {"start": [[0, 0], [0, 1]]},
        "formation": {"positions": [[0, 0], [0, 1]], "edges": [[0, 1]]},
        "goal": {"position": [5, 0]},
    },
    "32 robots": {
        "robots": {"start": _ring(32, 4.0), "radius": 0.1},
        "formation": {"positions": _ring(32, 4.0), "edges": [[i, (i + 1) % 32] for i in range(32)]},
        "goal": {"position": [10, 0]},
        "world": {"obstacles": [{"circle": {"center": [5, 0], "radius": 0.6}}]},
    },
}


def _run(
    name: str | dict, overrides: list[str], lean: bool, monkeypatch: pytest.MonkeyPatch
) -> tuple:
    calls: list[int] = []
    real = L.lean_batch

    def counted(*args: object) -> None:
        calls.append(1)
        real(*args)

    monkeypatch.setattr(L, "ENABLED", lean)
    monkeypatch.setattr(L, "lean_batch", counted)
    if isinstance(name, dict):
        s = scenario_from_dict(name, overrides=overrides)
    else:
        s = load_scenario(name, overrides)
    out = run_batch(s, episodes=8, seed=41, log_episodes=(0, 5))
    return out, len(calls)


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a == b


@pytest.mark.parametrize("case", [*CASES, *EDGES])
def test_lean_path_is_the_general_kernel_bit_for_bit(case: str, monkeypatch: pytest.MonkeyPatch) -> None:
    name, overrides = CASES[case] if case in CASES else (EDGES[case], [NO_FILTER, "planning.enabled=false"])
    general, n_general = _run(name, overrides, False, monkeypatch)
    lean, n_lean = _run(name, overrides, True, monkeypatch)
    assert n_general == 0 and n_lean == 1, "the case must run on the lean path"
    for rg, rl in zip(general.results, lean.results, strict=True):
        for f in dataclasses.fields(rg):
            assert _same(getattr(rg, f.name), getattr(rl, f.name)), (case, rg.episode, f.name)
    assert sorted(general.trajectories) == sorted(lean.trajectories) == [0, 5]
    for e, tg in general.trajectories.items():
        tl = lean.trajectories[e]
        for f in dataclasses.fields(tg):
            assert _same(getattr(tg, f.name), getattr(tl, f.name)), (case, e, f.name)


def test_the_cases_cover_every_outcome_the_step_decides() -> None:
    """The comparison above means something only where the episodes end in every way the step
    decides: at the goal, in a collision, stalled, trapped and at the horizon, and episodes the
    planner took over more than once."""
    seen: set[str] = set()
    takeovers = 0
    for name, overrides in CASES.values():
        out = run_batch(load_scenario(name, overrides), episodes=8, seed=41, log_episodes=())
        seen |= {r.failure or "success" for r in out.results}
        takeovers = max([takeovers, *(r.extras.get("takeovers", 0) for r in out.results)])
    assert {"success", "collision", "stalled", "trapped", "timeout"} <= seen, seen
    assert takeovers >= 2


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("exp2-two-obstacles", []),  # the safety filter (on by default)
        ("exp2-two-obstacles", [NO_FILTER, "comms.loss=0.2"]),  # comms: lost messages
        ("dense-plate", [NO_FILTER]),  # a payload
        ("grid-100", [NO_FILTER]),  # more robots than the all-pairs lists
    ],
)
def test_runs_that_need_the_general_kernel_get_it(
    name: str, overrides: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out, n_lean = _run(name, [*overrides, "sim.t_max=0.5"], True, monkeypatch)
    assert n_lean == 0 and len(out.results) == 8


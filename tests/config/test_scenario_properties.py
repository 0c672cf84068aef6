"""Property tests: random valid scenarios load and round-trip; random corruption is always reported."""

from __future__ import annotations

import copy
import math
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from omniform.config import (
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    scenario_hash,
    scenario_to_yaml,
)
from omniform.config.errors import item_type, model_keys, model_of

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def num(lo: float, hi: float) -> st.SearchStrategy[float | int]:
    """A finite number, sometimes given as an int (as YAML would)."""
    return st.one_of(
        st.floats(lo, hi, allow_nan=False, allow_infinity=False),
        st.integers(math.ceil(lo), math.floor(hi)),
    )


def point(lo: float = -20, hi: float = 20) -> st.SearchStrategy[list[float | int]]:
    return st.lists(num(lo, hi), min_size=2, max_size=2)


def goal_point() -> st.SearchStrategy[list[float | int]]:
    return st.tuples(num(-20, 20), num(-4, 20)).map(list)


@st.composite
def obstacle(draw: st.DrawFn) -> dict[str, Any]:
    """An obstacle in the band y in [-40, -10] (robots live elsewhere)."""
    cx, cy = draw(num(-20, 20)), draw(num(-40, -10))
    kind = draw(st.sampled_from(["circle", "polygon", "segment"]))
    if kind == "circle":
        out: dict[str, Any] = {"circle": {"center": [cx, cy], "radius": draw(num(0.05, 3))}}
    elif kind == "polygon":
        k = draw(st.integers(3, 7))
        r = draw(st.floats(0.2, 3))
        phase = draw(st.floats(0, 2 * math.pi))
        sign = draw(st.sampled_from([1, -1]))
        out = {
            "polygon": [
                [
                    cx + r * math.cos(phase + sign * 2 * math.pi * i / k),
                    cy + r * math.sin(phase + sign * 2 * math.pi * i / k),
                ]
                for i in range(k)
            ]
        }
    else:
        dx, dy = draw(st.floats(0.1, 5)), draw(st.floats(-5, 5))
        out = {"segment": {"from": [cx, cy], "to": [cx + dx, cy + dy]}}
    motion = draw(st.sampled_from([None, "velocity", "waypoints"]))
    if motion == "velocity":
        out["motion"] = {"velocity": draw(point(-1, 1))}
    elif motion == "waypoints":
        out["motion"] = {
            "waypoints": draw(st.lists(point(), min_size=1, max_size=3)),
            "speed": draw(num(0.01, 2)),
            "loop": draw(st.booleans()),
        }
    return out


def maybe(draw: st.DrawFn, section: dict[str, Any]) -> dict[str, Any]:
    """A random subset of a section's keys (defaults fill the rest)."""
    keys = draw(st.sets(st.sampled_from(sorted(section)))) if section else set()
    return {k: section[k] for k in sorted(keys)}


@st.composite
def scenario_dict(draw: st.DrawFn) -> dict[str, Any]:
    n = draw(st.integers(2, 6))
    radius = draw(st.sampled_from([0, 0, 0.1, 0.4]))
    jitter = st.floats(-0.9, 0.9)
    positions = [[3 * i + draw(jitter), draw(jitter)] for i in range(n)]
    starts = [[3 * i + draw(jitter), 20 + draw(jitter)] for i in range(n)]
    data: dict[str, Any] = {
        "robots": {"start": starts, "radius": radius},
        "formation": {"positions": positions},
        # goal points above y = -4: the robots' places there stay clear of the obstacles' band
        "goal": {"position": draw(goal_point())}
        if draw(st.booleans())
        else {"waypoints": draw(st.lists(goal_point(), min_size=1, max_size=4)), "speed": draw(num(0.01, 3))},
    }
    if draw(st.booleans()):
        data["robots"]["start_noise_sd"] = draw(num(0, 2))
    if draw(st.booleans()):
        order = draw(st.permutations(range(n)))
        edges = {tuple(sorted((order[i], order[i + 1]))) for i in range(n - 1)}
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        edges |= set(draw(st.lists(st.sampled_from(pairs), max_size=4)))
        data["formation"]["edges"] = [
            list(e) if draw(st.booleans()) else list(e)[::-1] for e in sorted(edges)
        ]
        n_edges = len(edges)
    else:
        n_edges = n * (n - 1) // 2
    if draw(st.booleans()):
        data["formation"]["weights"] = (
            draw(num(0.01, 5))
            if draw(st.booleans())
            else draw(st.lists(num(0.01, 5), min_size=n_edges, max_size=n_edges))
        )
    if draw(st.booleans()):
        data["world"] = {"obstacles": draw(st.lists(obstacle(), max_size=4))}
    if draw(st.booleans()):
        gains = {k: draw(num(0, 500)) for k in ("c_f", "c_p", "c_i", "c_d", "c_alpha", "c_zeta")}
        fixes = {
            "alpha_continuous": draw(st.sampled_from([None, True, False])),
            "zeta_leak": draw(st.one_of(st.none(), num(0, 5))),
            "tangential": draw(st.one_of(st.none(), num(0, 1))),
            "anti_windup": draw(st.one_of(st.none(), num(0.01, 50))),
            "zeta_max": draw(st.one_of(st.none(), num(0.01, 50))),
        }
        controller = {
            "type": draw(st.sampled_from(["reactive", "dwa"])),
            "variant": draw(st.sampled_from(["default", "thesis"])),
            "gains": maybe(draw, gains),
            "safe_distance": draw(num(0.01, 3)),
            "centroid": draw(st.sampled_from(["coordinator", "local", "consensus"])),
            "terms": maybe(
                draw, {k: draw(st.booleans()) for k in ("formation", "group", "avoidance", "diffusion")}
            ),
            "fixes": maybe(draw, fixes),
        }
        data["controller"] = maybe(draw, controller)
    if draw(st.booleans()):
        dz, lo, hi = sorted([draw(st.floats(0, 0.2)), draw(st.floats(0, 0.5)), draw(st.floats(0.6, 3))])
        data["actuator"] = {
            "deadzone": dz,
            "min_speed": lo,
            "max_speed": hi,
            "max_accel": draw(st.one_of(st.none(), num(0.1, 5))),  # null: no limit over time
            "enabled": draw(st.booleans()),
        }
    if draw(st.booleans()):
        dt = draw(st.floats(0.001, 0.1))
        sim = {"seed": draw(st.integers(0, 2**31)), "episodes": draw(st.integers(1, 100))}
        data["sim"] = {"dt": dt, "t_max": dt * draw(st.integers(1, 10**5)), **maybe(draw, sim)}
    if draw(st.booleans()):
        data["success"] = {"formation_tolerance": draw(num(0.01, 1)), "settle_time": draw(num(0, 5))}
    if draw(st.booleans()):
        data["sensing"] = {"mode": draw(st.sampled_from(["ideal", "lidar"]))}
    if draw(st.booleans()):
        text = st.text(st.characters(codec="ascii", categories=["L", "N", "P", "Zs"]), max_size=30)
        data["name"] = draw(text)
        data["description"] = "\n".join(draw(st.lists(text, max_size=3)))
    return data


@pytest.fixture(scope="module")
def workdir() -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@SETTINGS
@given(data=scenario_dict())
def test_random_valid_scenarios_round_trip(data: dict[str, Any], workdir: Path) -> None:
    try:
        s = scenario_from_dict(data)
    except ScenarioError as err:
        # combinations the physics checks refuse, not valid scenarios: the thesis variant's gain too
        # high for the drawn step, a DWA period longer than the drawn run, a DWA without an
        # acceleration limit (actuator.max_accel null)
        refused = ("formation loop is unstable", "DWA would decide once", "the DWA needs an acceleration")
        assume(not all(any(r in m for r in refused) for _, m in err.problems))
        raise
    assert s.n_robots == len(data["robots"]["start"])
    path = workdir / "roundtrip.yaml"
    path.write_text(scenario_to_yaml(s), encoding="utf-8")
    again = load_scenario(path)
    assert again == s
    assert scenario_hash(again) == scenario_hash(s)


def _all_field_keys(model: type[BaseModel], seen: set[str] | None = None) -> set[str]:
    """Every key any scenario model accepts, so a corruption key is never accidentally valid."""
    seen = set() if seen is None else seen
    for key, tp in model_keys(model).items():
        seen.add(key)
        sub = model_of(tp)
        if sub is None:
            sub = model_of(item_type(tp, 0)) if item_type(tp, 0) is not None else None
        if sub is not None and sub is not model:
            _all_field_keys(sub, seen)
    return seen


VALID_KEYS = _all_field_keys(Scenario)


def _mappings(node: Any) -> list[dict[str, Any]]:
    """All mappings inside a raw scenario (including the root)."""
    out: list[dict[str, Any]] = []
    if isinstance(node, dict):
        out.append(node)
        for v in node.values():
            out.extend(_mappings(v))
    elif isinstance(node, list):
        for v in node:
            out.extend(_mappings(v))
    return out


@SETTINGS
@given(
    data=scenario_dict(),
    pick=st.integers(0, 10**6),
    key=st.text(st.sampled_from("abcdefghijklmnopqrstuvwxyz_0123456789"), min_size=1, max_size=12).filter(
        lambda k: k not in VALID_KEYS
    ),
    value=st.one_of(st.integers(), st.text(max_size=5), st.none(), st.lists(st.integers(), max_size=2)),
)
def test_random_extra_key_is_always_reported(data: dict[str, Any], pick: int, key: str, value: Any) -> None:
    corrupt = copy.deepcopy(data)
    targets = _mappings(corrupt)
    targets[pick % len(targets)][key] = value
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(corrupt)
    lines = str(info.value).splitlines()
    assert any(key in line.split(": ", 1)[0] and "unknown key" in line for line in lines)


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _leaves(v, (*path, k))]
    if isinstance(node, list) and node:
        return [p for i, v in enumerate(node) for p in _leaves(v, (*path, i))]
    return [path]


@SETTINGS
@given(
    data=scenario_dict(),
    pick=st.integers(0, 10**6),
    junk=st.sampled_from([math.nan, math.inf, -1e300, "x", None, [], [1, 2, 3], {"a": 1}, True, -1, 0]),
)
def test_random_bad_value_never_escapes_as_other_exception(
    data: dict[str, Any], pick: int, junk: Any
) -> None:
    corrupt = copy.deepcopy(data)
    leaves = [p for p in _leaves(corrupt) if p]
    where = leaves[pick % len(leaves)]
    node: Any = corrupt
    for part in where[:-1]:
        node = node[part]
    node[where[-1]] = junk
    try:
        scenario_from_dict(corrupt)
    except ScenarioError as err:
        for line in str(err).splitlines():
            assert ": " in line

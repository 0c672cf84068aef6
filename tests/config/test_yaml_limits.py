"""The strict YAML loader: libyaml's speed, PyYAML's safe results, and bounded depth and aliases."""

from __future__ import annotations

import time
from typing import Any

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from omniform.config import ScenarioError
from omniform.config.common import short_repr
from omniform.config.limits import MAX_YAML_DEPTH
from omniform.config.loader import parse_yaml

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=12),
)
documents = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=6), inner, max_size=5)
    ),
    max_leaves=40,
)


@settings(max_examples=60, deadline=None)
@given(doc=documents, flow=st.booleans())
def test_the_strict_loader_reads_what_pyyaml_reads(doc: Any, flow: bool) -> None:
    text = yaml.safe_dump(doc, default_flow_style=flow)
    assert parse_yaml(text) == yaml.safe_load(text)


@settings(max_examples=100, deadline=None)
@given(value=documents, limit=st.integers(4, 80))
def test_short_repr_is_the_start_of_repr(value: Any, limit: int) -> None:
    full = repr(value)
    shown = short_repr(value, limit)
    if len(full) <= limit:
        assert shown == full
    else:
        assert len(shown) == limit and shown.endswith("...") and full.startswith(shown[:-3])


def test_short_repr_of_an_alias_bomb_is_instant() -> None:
    x: list[Any] = []
    for _ in range(200):  # 2^200 leaves when expanded
        x = [x, x]
    t0 = time.perf_counter()
    assert short_repr(x) == "[" * 57 + "..."
    assert time.perf_counter() - t0 < 1.0  # expanding it would never end


def _nest(depth: int, kind: str) -> str:
    if kind == "flow-list":
        return "[" * depth + "]" * depth
    if kind == "flow-map":
        return "{a: " * depth + "1" + "}" * depth
    if kind == "block-map":
        return "".join(" " * i + "a:\n" for i in range(depth)) + " " * depth + "1\n"
    return "".join(" " * (2 * i) + "-\n" for i in range(depth)) + " " * (2 * depth) + "1\n"


KINDS = ("flow-list", "flow-map", "block-map", "block-seq")


@pytest.mark.parametrize("kind", KINDS)
def test_nesting_up_to_the_limit_loads(kind: str) -> None:
    assert parse_yaml(_nest(MAX_YAML_DEPTH - 1, kind)) is not None


@pytest.mark.parametrize("depth", [MAX_YAML_DEPTH + 1, 999, 100_000])
@pytest.mark.parametrize("kind", KINDS)
def test_deeper_nesting_is_refused_with_its_place(kind: str, depth: int) -> None:
    if kind.startswith("block") and depth > 999:
        depth = 999  # a block document that deep is 50 MB of indentation; libyaml's limit is 1000
    with pytest.raises(ScenarioError) as err:
        parse_yaml(_nest(depth, kind), "deep.yaml")
    msg = str(err.value)
    assert msg.startswith("deep.yaml: malformed YAML at line ")
    assert "nested deeper than 100 levels" in msg or "maximum nesting depth" in msg


def _bomb(fanout: int, levels: int, where: str) -> str:
    lines = [f"a0: &a0 [{', '.join(['x'] * fanout)}]"]
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * fanout)}]")
    lines.append(f"{where}: *a{levels - 1}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(("fanout", "levels"), [(9, 9), (10, 10), (2, 60), (300, 4)])
@pytest.mark.parametrize("where", ["description", "robots", "world"])
def test_an_alias_bomb_is_refused_before_it_expands(fanout: int, levels: int, where: str) -> None:
    t0 = time.perf_counter()
    with pytest.raises(ScenarioError) as err:
        parse_yaml(_bomb(fanout, levels, where))
    assert "aliases expand the document by more than 1,000,000 nodes" in str(err.value)
    assert time.perf_counter() - t0 < 5.0  # refused up front; expanding would take hours


def test_aliases_that_share_a_little_are_fine() -> None:
    data = parse_yaml(_bomb(10, 5, "description"))  # 10^5 expanded nodes
    assert len(data["description"]) == 10


@pytest.mark.parametrize("text", ["a: &a [*a]", "a: &a {b: *a}", "a: &a [1, [2, *a]]"])
def test_a_recursive_alias_is_refused(text: str) -> None:
    with pytest.raises(ScenarioError, match="recursive alias"):
        parse_yaml(text)


def test_duplicate_keys_deep_inside_are_still_refused() -> None:
    with pytest.raises(ScenarioError, match="duplicate key 'k'"):
        parse_yaml("a:\n  b:\n    - {k: 1, k: 2}\n")
    assert parse_yaml("x: &x {a: 1}\ny: {<<: *x, b: 2}\n") == {"x": {"a": 1}, "y": {"a": 1, "b": 2}}


def test_libyaml_loader_reads_a_large_scenario_like_pyyaml() -> None:
    """The strict loader runs on libyaml's C parser (its speed is a benchmark matter, not a test's)
    and reads what PyYAML's pure-Python safe loader reads."""
    body = "".join(f"  - circle: {{center: [{i}, {i % 7}], radius: 0.5}}\n" for i in range(1000))
    text = "world:\n  obstacles:\n" + body
    assert parse_yaml(text) == yaml.load(text, Loader=yaml.SafeLoader)

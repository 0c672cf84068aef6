"""Loading scenarios: YAML parsing, built-ins, ``--set`` overrides, hashing and dumping."""

from __future__ import annotations

import copy
import hashlib
import json
import re
from collections.abc import Iterator, Mapping, MutableMapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from .common import Problem, short_repr
from .errors import (
    ScenarioError,
    format_path,
    item_type,
    model_keys,
    model_of,
    problems_from_validation_error,
    unknown_key_message,
)
from .limits import MAX_ALIAS_NODES, MAX_YAML_DEPTH
from .plugins import load_plugins
from .scenario_model import Scenario, positions_mismatch

BUILTIN_PACKAGE = "omniform.config"
BUILTIN_DIR = "builtin"


# --------------------------------------------------------------------------------------------
# YAML


class _StrictLoader(yaml.CSafeLoader):
    """Safe YAML loader on libyaml's parser (4 × faster than PyYAML's pure-Python one on a 1.8 MB
    scenario of obstacles; the Python constructor is the rest).

    On top of PyYAML's safe loader it rejects duplicate keys in a mapping, documents nested deeper
    than :data:`~omniform.config.limits.MAX_YAML_DEPTH` levels, recursive aliases, and aliases that
    expand the document by more than :data:`~omniform.config.limits.MAX_ALIAS_NODES` nodes (an
    alias bomb), all before a Python object is built.
    """

    def __init__(self, text: str) -> None:
        super().__init__(text)
        # without an anchor there is no alias: the document is a tree, checked by a cheaper walk
        self.tree = "&" not in text

    def get_single_data(self) -> Any:
        node = self.get_single_node()
        if node is None:
            return None
        if self.tree:
            _check_tree(node)
        else:
            _check_graph(node)
        return self.construct_document(node)


def _children(node: yaml.Node) -> list[yaml.Node]:
    """The nodes directly under ``node``: a mapping's keys and values, a sequence's items."""
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return list(node.value) if isinstance(node, yaml.SequenceNode) else []


def _containers(node: yaml.Node) -> list[yaml.Node]:
    """The collection nodes directly under ``node`` (scalars are leaves: one node, one level)."""
    return [n for n in _children(node) if not isinstance(n, yaml.ScalarNode)]


def _too_deep(node: yaml.Node) -> yaml.composer.ComposerError:
    return yaml.composer.ComposerError(
        None, None, f"nested deeper than {MAX_YAML_DEPTH} levels", node.start_mark
    )


def _check_tree(root: yaml.Node) -> None:
    """Refuse a document without aliases that is nested deeper than ``MAX_YAML_DEPTH``."""
    stack = [(root, 1)]
    while stack:
        node, level = stack.pop()
        if level > MAX_YAML_DEPTH:
            raise _too_deep(node)
        stack.extend((k, level + 1) for k in _containers(node))


#: Cap of the expanded node counts: keeps them small integers however deep an alias bomb goes.
_HUGE = 10**18


def _check_graph(root: yaml.Node) -> None:
    """Refuse a node graph (a document with aliases) that is too deep, recursive, or whose aliases
    expand it by more than ``MAX_ALIAS_NODES`` nodes.

    One iterative post-order pass over the distinct nodes (an alias shares its node), so it costs
    the size of the text, never the size of the expanded document. Raises a ``ComposerError``.
    """
    size: dict[int, int] = {}  # expanded node count under each collection node (capped)
    depth: dict[int, int] = {}
    distinct = 0
    entered: set[int] = set()  # the nodes on the path from the root to the current node
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, finished = stack.pop()
        key = id(node)
        kids = _containers(node)
        if finished:
            entered.discard(key)
            leaves = len(_children(node)) - len(kids)  # the scalars directly under it
            distinct += 1 + leaves
            size[key] = min(_HUGE, 1 + leaves + sum(size[id(k)] for k in kids))
            depth[key] = 1 + max((depth[id(k)] for k in kids), default=0)  # levels of collections
            if depth[key] > MAX_YAML_DEPTH:
                raise _too_deep(node)
            continue
        if key in size:
            continue
        if key in entered:
            raise yaml.composer.ComposerError(
                None, None, "recursive alias (a node that contains itself)", node.start_mark
            )
        entered.add(key)
        stack.append((node, True))
        stack.extend((k, False) for k in kids if id(k) not in size)
    if size.get(id(root), 1) - distinct > MAX_ALIAS_NODES:
        raise yaml.composer.ComposerError(
            None,
            None,
            f"aliases expand the document by more than {MAX_ALIAS_NODES:,} nodes (an alias bomb?); "
            "write the repeated parts out or use fewer aliases",
            root.start_mark,
        )


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> Iterator[dict[Any, Any]]:
    """A mapping whose keys are unique; a generator like PyYAML's own, so that nested mappings are
    built one after the other instead of by recursion."""
    seen: set[Any] = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            duplicate = key in seen
            seen.add(key)
        except TypeError:  # unhashable key: let the base constructor report it
            continue
        if duplicate:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"duplicate key {short_repr(key)}",
                key_node.start_mark,
            )
    data: dict[Any, Any] = {}
    yield data
    data.update(loader.construct_mapping(node))


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _yaml_error(err: yaml.YAMLError, label: str) -> ScenarioError:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    context = getattr(err, "context", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    text = f"{problem} ({context})" if context and context not in str(problem) else str(problem)
    return ScenarioError([(label, f"malformed YAML{where}: {text}")], source=label)


def parse_yaml(text: str, label: str = "<string>") -> Any:
    """Parse YAML text (safe, duplicate keys rejected); errors become a ``ScenarioError``."""
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as err:
        raise _yaml_error(err, label) from None


# --------------------------------------------------------------------------------------------
# Built-ins


def _builtin_dir() -> Any:
    return resources.files(BUILTIN_PACKAGE).joinpath(BUILTIN_DIR)


def builtin_names() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    names = [e.name[: -len(".yaml")] for e in _builtin_dir().iterdir() if e.name.endswith(".yaml")]
    return sorted(names)


def _builtin_text(name: str) -> str:
    text: str = _builtin_dir().joinpath(f"{name}.yaml").read_text(encoding="utf-8")
    return text


def list_builtin() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every built-in scenario, sorted by name."""
    out = []
    for name in builtin_names():
        data = parse_yaml(_builtin_text(name), f"builtin:{name}")
        desc = str(data.get("description", "")) if isinstance(data, Mapping) else ""
        lines = desc.strip().splitlines()
        out.append((name, lines[0].strip() if lines else ""))
    return out


# --------------------------------------------------------------------------------------------
# Overrides

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)((?:\[\d+\])*)$")


def _parse_key(key: str, raw: str) -> list[str | int]:
    parts: list[str | int] = []
    for piece in key.split("."):
        m = _PART.match(piece.strip())
        if m is None:
            raise ScenarioError([("--set", f"malformed key {key!r} in {raw!r} (expected e.g. sim.episodes)")])
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return parts


_EXP_NUMBER = re.compile(r"[-+]?\d+(\.\d*)?[eE][-+]?\d+")


def parse_override(raw: str) -> tuple[list[str | int], Any]:
    """Split ``dotted.key=value`` into key parts and the YAML-parsed value."""
    if "=" not in raw:
        raise ScenarioError([("--set", f"expected KEY=VALUE, got {raw!r}")])
    key, _, text = raw.partition("=")
    parts = _parse_key(key.strip(), raw)
    try:
        value = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as err:
        problem = getattr(err, "problem", None) or str(err)
        raise ScenarioError([(format_path(parts), f"malformed value {text!r} in --set: {problem}")]) from None
    if isinstance(value, str) and _EXP_NUMBER.fullmatch(value.strip()):
        # YAML 1.1 reads 1e9 (no dot) as a string; on the command line it is meant as a number
        value = float(value)
    return parts, value


def _at(path: Sequence[str | int], message: str) -> ScenarioError:
    """The error of one problem at ``path`` (key parts) of a ``--set`` override."""
    return ScenarioError([(format_path(path), message)])


def apply_override(data: MutableMapping[str, Any], raw: str) -> None:
    """Apply one ``dotted.key=value`` override to a raw scenario mapping, in place.

    Keys are checked against the scenario schema (unknown key -> ``ScenarioError`` with the
    nearest valid key); list items can be addressed as ``key[i]``; missing mappings are created.
    """
    parts, value = parse_override(raw)
    tp: Any = Scenario
    node: Any = data
    for depth, part in enumerate(parts):
        here = parts[: depth + 1]
        last = depth == len(parts) - 1
        if isinstance(part, str):
            model = model_of(tp)
            if model is None:
                raise _at(here, f"unknown key ({format_path(parts[:depth])} is not a mapping)")
            keys = model_keys(model)
            if part not in keys:
                raise _at(here, unknown_key_message(part, list(keys)))
            tp = keys[part]
        else:
            if item_type(tp, 0) is None or not isinstance(node, list):
                raise _at(here, f"{format_path(parts[:depth])} is not a list")
            sub = item_type(tp, part)
            if sub is None or part >= len(node):
                raise _at(here, f"index out of range ({format_path(parts[:depth])} has {len(node)} items)")
            tp = sub
        if last:
            node[part] = value
            return
        child = node[part] if isinstance(part, int) else node.get(part)
        if isinstance(parts[depth + 1], str):
            if model_of(tp) is None:
                raise _at(parts[: depth + 2], f"unknown key ({format_path(here)} is not a mapping)")
            if child is None:
                child = {}
            elif isinstance(child, Mapping):
                child = dict(child)
            else:
                raise _at(here, f"cannot set a key inside {short_repr(child)} (not a mapping)")
        elif isinstance(child, (list, tuple)):
            child = list(child)
        node[part] = child
        node = child


# --------------------------------------------------------------------------------------------
# Building, loading, dumping


def _build(
    data: Any, name_hint: str, overrides: Sequence[str], source: str, base: Path | None = None
) -> Scenario:
    if data is None:
        raise ScenarioError([("scenario", "the scenario is empty")], source=source)
    if not isinstance(data, Mapping):
        raise ScenarioError(
            [("scenario", f"expected a mapping at the top level, got {short_repr(data)}")], source=source
        )
    raw: dict[str, Any] = copy.deepcopy(dict(data))
    found: list[Problem] = []
    for item in overrides:
        try:
            apply_override(raw, item)
        except ScenarioError as err:
            found.extend(err.problems)
    if found:
        raise ScenarioError(found, source=source)
    # plugins register the parts the rest of the scenario may name: imported before validation
    if "plugins" in raw:
        raw["plugins"], found = load_plugins(raw["plugins"], base)
        if found:
            raise ScenarioError(found, source=source)
    if name_hint and "name" not in raw:
        raw["name"] = name_hint
    try:
        return Scenario.model_validate(raw)
    except ValidationError as err:
        found = problems_from_validation_error(err, Scenario)
        mismatch = _length_mismatch(raw)
        if mismatch is not None and mismatch not in found:
            found.insert(0, mismatch)
        raise ScenarioError(found, source=source) from None


def _length_mismatch(raw: Mapping[str, Any]) -> Problem | None:
    """The positions/start count problem, found on raw data (so it is reported with other errors)."""
    robots, formation = raw.get("robots"), raw.get("formation")
    if not (isinstance(robots, Mapping) and isinstance(formation, Mapping)):
        return None
    start, positions = robots.get("start"), formation.get("positions")
    if isinstance(start, list) and isinstance(positions, list) and len(start) != len(positions):
        return positions_mismatch(len(positions), len(start))
    return None


def scenario_from_dict(
    data: Mapping[str, Any], name_hint: str = "", overrides: Sequence[str] = ()
) -> Scenario:
    """Validate a raw scenario mapping (as read from YAML). ``name_hint`` is used if ``name`` is absent."""
    return _build(data, name_hint, overrides, source=name_hint)


def load_scenario(source: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load a built-in scenario by name, or a YAML file by path, and apply ``--set`` overrides."""
    if isinstance(overrides, str):
        overrides = [overrides]
    names = builtin_names()
    if isinstance(source, str) and source in names:
        label = source
        text = _builtin_text(source)
        hint = source
    else:
        path = Path(source)
        label = str(path)
        if not path.is_file():
            listing = ", ".join(names)
            what = "no such file" if path.exists() is False else "not a file"
            raise ScenarioError(
                [
                    (
                        "scenario",
                        f"{str(source)!r}: {what}, and not a built-in scenario (built-ins: {listing})",
                    )
                ],
                source=label,
            )
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError([("scenario", f"cannot read {label}: {err}")], source=label) from None
        hint = path.stem
    data = parse_yaml(text, label)
    base = None if isinstance(source, str) and source in names else Path(source).resolve().parent
    return _build(data, hint, overrides, source=label, base=base)


def scenario_hash(s: Scenario) -> str:
    """SHA-256 (hex) of the canonical JSON of the fully resolved scenario."""
    canon = json.dumps(s.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canon.encode("utf-8")).hexdigest()


class _Dumper(yaml.SafeDumper):
    """YAML dumper: block mappings, flow style for points and lists of points/numbers."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.SequenceNode:
    def scalar(v: Any) -> bool:
        return not isinstance(v, (list, tuple, dict))

    flow = all(scalar(v) or (isinstance(v, (list, tuple)) and all(scalar(x) for x in v)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


def _represent_str(dumper: yaml.SafeDumper, data: str) -> yaml.ScalarNode:
    style = "|" if "\n" in data else None
    return dumper.represent_scalar("tag:yaml.org,2002:str", data, style=style)


_Dumper.add_representer(list, _represent_list)
_Dumper.add_representer(str, _represent_str)


def scenario_to_yaml(s: Scenario) -> str:
    """The fully resolved scenario as YAML text (loads back to an equal model)."""
    text: str = yaml.dump(
        s.model_dump(mode="json"), Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=100
    )
    return text

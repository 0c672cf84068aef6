"""Parameter sweeps: sweep files, their cells and their chunks.

A sweep file (YAML) names a base scenario, optional overrides (``set:``) and a ``grid:`` of
dotted scenario keys to lists of values; the cartesian product of the lists is the sweep's
*cells*. Every cell runs ``episodes`` episodes, cut into *chunks* (one ``run_batch`` call each),
made one at a time; :mod:`omniform.experiments.sweep_run` runs them into a results store.

See ``docs/experiments.md`` for the file format.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError

from omniform.config import Scenario, ScenarioError, builtin_names, load_scenario, parse_yaml, scenario_hash
from omniform.config.common import Int, Problem, StrictModel, short_repr
from omniform.config.errors import problems_from_validation_error
from omniform.config.limits import MAX_EPISODES, MAX_SEED, MAX_SWEEP_CELLS

BUILTIN_PACKAGE = "omniform.experiments"
BUILTIN_DIR = "builtin_sweeps"

#: Episodes per chunk when a sweep file does not say.
DEFAULT_CHUNK = 100


class SweepError(ValueError):
    """An invalid sweep file. ``str(err)`` is a header line plus one line per problem (path first)."""

    def __init__(self, problems: Sequence[Problem], source: str = "") -> None:
        items: list[Problem] = []
        for p in problems:
            if p not in items:
                items.append((str(p[0]), str(p[1])))
        self.problems = items
        self.source = source
        head = f"invalid sweep {source}" if source else "invalid sweep"
        lines = [f"{p}: {m}" if p else m for p, m in items]
        super().__init__("\n".join([head, *lines]))


# --------------------------------------------------------------------------------------------
# The file model


class SeedPolicy(StrictModel):
    """Seeds of a sweep (``seed:``). ``same``: every cell uses seeds base .. base+episodes-1
    (common random numbers); ``offset``: cell c uses base + c*episodes onwards."""

    base: Int = Field(default=0, ge=0, le=MAX_SEED, description="First seed, 0..2^62; default 0.")
    per_cell: Literal["same", "offset"] = Field(default="same", description="same | offset; default same.")


GridValues = Annotated[list[Any], Field(min_length=1)]


class SweepFile(StrictModel):
    """A sweep file, validated (unknown keys are an error)."""

    name: str = Field(default="", description="Sweep name; default the file or built-in name.")
    description: str = Field(default="", description="Free text; the first line is a summary.")
    base: str = Field(
        description="Base scenario: a built-in name or a YAML path (relative to the sweep file)."
    )
    set_: dict[str, Any] = Field(
        default_factory=dict, alias="set", description="Overrides: dotted key -> value."
    )
    grid: dict[str, GridValues] = Field(
        default_factory=dict, description="Dotted scenario key -> list of values; the cells are the product."
    )
    episodes: Int = Field(ge=1, le=MAX_EPISODES, description="Episodes per cell, 1..10^7.")
    seed: SeedPolicy = Field(default_factory=SeedPolicy, description="Seed policy (see SeedPolicy).")
    chunk: Int = Field(
        default=DEFAULT_CHUNK, ge=1, le=MAX_EPISODES, description="Episodes per chunk, 1..10^7; default 100."
    )


# --------------------------------------------------------------------------------------------
# Resolved sweeps


@dataclass(frozen=True)
class Cell:
    """One grid point: its parameters, fully resolved scenario and seed range."""

    index: int
    params: dict[str, Any]
    scenario: Scenario
    scenario_hash: str
    seed_base: int
    episodes: int

    @property
    def label(self) -> str:
        """``c_f=8, c_alpha=300`` (last part of each key)."""
        return _label(self.params)

    @property
    def seeds(self) -> range:
        return range(self.seed_base, self.seed_base + self.episodes)


@dataclass(frozen=True)
class Chunk:
    """Episodes ``seed .. seed+n-1`` of one cell: one ``run_batch`` call."""

    cell: int
    seed: int
    n: int


@dataclass(frozen=True)
class Sweep:
    """A loaded, validated sweep: every cell's scenario has been resolved."""

    name: str
    description: str
    source: str
    content: str
    spec: SweepFile
    cells: list[Cell]

    @property
    def grid_keys(self) -> list[str]:
        return list(self.spec.grid)

    @property
    def total_episodes(self) -> int:
        return sum(c.episodes for c in self.cells)

    @property
    def n_chunks(self) -> int:
        """Number of chunks (without making them)."""
        return sum(-(-c.episodes // self.spec.chunk) for c in self.cells)

    def chunks(self) -> Iterator[Chunk]:
        """All chunks, cell by cell in seed order, made one at a time."""
        for c in self.cells:
            yield from cell_chunks(c, self.spec.chunk)


def cell_chunks(cell: Cell, size: int, skip: frozenset[int] = frozenset()) -> Iterator[Chunk]:
    """The chunks of ``size`` episodes of one cell in seed order, but those whose index is in ``skip``."""
    for k, lo in enumerate(range(0, cell.episodes, size)):
        if k not in skip:
            yield Chunk(cell.index, cell.seed_base + lo, min(size, cell.episodes - lo))


def short_key(key: str) -> str:
    """Last part of a dotted key (``controller.gains.c_f`` -> ``c_f``)."""
    return key.rsplit(".", 1)[-1]


def fmt_value(v: Any) -> str:
    """A grid value for labels and table headers, as written (``8``, ``1.0``, ``0.7``, ``thesis``)."""
    if isinstance(v, (str, int, float)):
        return str(v)
    return json.dumps(v)


def _label(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{short_key(k)}={fmt_value(v)}" for k, v in params.items()) or "base"


def override(key: str, value: Any) -> str:
    """``key=value`` in the ``--set`` syntax (the value as JSON, which is YAML)."""
    return f"{key}={json.dumps(value)}"


# --------------------------------------------------------------------------------------------
# Loading


def _builtin_dir() -> Any:
    return resources.files(BUILTIN_PACKAGE).joinpath(BUILTIN_DIR)


def builtin_sweep_names() -> list[str]:
    """Names of the built-in sweeps, sorted."""
    return sorted(e.name[: -len(".yaml")] for e in _builtin_dir().iterdir() if e.name.endswith(".yaml"))


def list_builtin_sweeps() -> list[tuple[str, str]]:
    """``(name, one-line description)`` of every built-in sweep."""
    out = []
    for name in builtin_sweep_names():
        data = parse_yaml(_builtin_dir().joinpath(f"{name}.yaml").read_text(encoding="utf-8"), name)
        desc = str(data.get("description", "")).strip().splitlines() if isinstance(data, Mapping) else []
        out.append((name, desc[0].strip() if desc else ""))
    return out


def _read_source(source: str | Path) -> tuple[str, str, str, Path | None]:
    """``(label, text, name hint, directory for relative paths)`` of a built-in name or a file."""
    if isinstance(source, str) and source in builtin_sweep_names():
        text = _builtin_dir().joinpath(f"{source}.yaml").read_text(encoding="utf-8")
        return source, text, source, None
    path = Path(source)
    if not path.is_file():
        listing = ", ".join(builtin_sweep_names())
        raise SweepError(
            [("sweep", f"{str(source)!r}: no such file, and not a built-in sweep (built-ins: {listing})")],
            source=str(source),
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise SweepError([("sweep", f"cannot read {path}: {err}")], source=str(path)) from None
    return str(path), text, path.stem, path.parent


def load_sweep(source: str | Path) -> Sweep:
    """Load a built-in sweep by name or a sweep YAML file, and resolve every cell's scenario.

    Raises :class:`SweepError` listing every problem: of the file itself, and of any cell whose
    scenario does not load (unknown grid key, invalid value, ...), before anything runs.
    """
    label, text, hint, directory = _read_source(source)
    return sweep_from_text(text, label=label, name_hint=hint, directory=directory)


def sweep_from_text(
    text: str, label: str = "<string>", name_hint: str = "", directory: Path | None = None
) -> Sweep:
    """Parse and validate sweep YAML text (see :func:`load_sweep`)."""
    try:
        data = parse_yaml(text, label)
    except ScenarioError as err:
        raise SweepError(err.problems, source=label) from None
    if not isinstance(data, Mapping):
        raise SweepError(
            [("sweep", f"expected a mapping at the top level, got {short_repr(data)}")], source=label
        )
    try:
        spec = SweepFile.model_validate(data)
    except ValidationError as err:
        raise SweepError(problems_from_validation_error(err, SweepFile), source=label) from None
    return _resolve(spec, text, label, name_hint, directory)


def _base_ref(base: str, directory: Path | None) -> str:
    if base in builtin_names():
        return base
    p = Path(base)
    if not p.is_absolute() and directory is not None and (directory / p).is_file():
        return str(directory / p)
    return base


def _origin(path: str, keys: Sequence[str]) -> str | None:
    """The key (of ``keys``) that a problem path belongs to, if any."""
    for k in sorted(keys, key=len, reverse=True):
        if path == k or path.startswith((k + ".", k + "[")):
            return k
    return None


def _resolve(spec: SweepFile, text: str, label: str, name_hint: str, directory: Path | None) -> Sweep:
    found: list[Problem] = []
    for k in spec.grid:
        if k in spec.set_:
            found.append((f"grid.{k}", "also given in set (a key is either fixed or swept)"))
        values = spec.grid[k]
        for i, v in enumerate(values):
            if v in values[:i]:
                found.append((f"grid.{k}[{i}]", f"duplicate value {short_repr(v)}"))
    if found:
        raise SweepError(found, source=label)
    base = _base_ref(spec.base, directory)
    set_overrides = [override(k, v) for k, v in spec.set_.items()]
    keys = list(spec.grid)
    n_cells = math.prod(len(v) for v in spec.grid.values())
    if n_cells > MAX_SWEEP_CELLS:
        sizes = " x ".join(str(len(v)) for v in spec.grid.values())
        raise SweepError(
            [
                (
                    "grid",
                    f"{sizes} = {n_cells:.3g} cells; at most {MAX_SWEEP_CELLS} (each cell's scenario is "
                    "validated before anything runs): split the sweep or use fewer values",
                )
            ],
            source=label,
        )
    cells: list[Cell] = []
    grouped: dict[Problem, list[int]] = {}
    params_of: list[dict[str, Any]] = []
    combos = list(itertools.product(*spec.grid.values())) if keys else [()]
    for index, combo in enumerate(combos):
        params = dict(zip(keys, combo, strict=True))
        params_of.append(params)
        try:
            scenario = load_scenario(base, [*set_overrides, *(override(k, v) for k, v in params.items())])
        except ScenarioError as err:
            for p, m in err.problems:
                key: Problem
                if _origin(p, keys) is not None:
                    key = (f"grid.{p}", m)
                elif _origin(p, list(spec.set_)) is not None:
                    key = (f"set.{p}", m)
                elif p == "scenario" and "built-in" in m:
                    key = ("base", m)
                else:
                    key = (p or "scenario", m)
                grouped.setdefault(key, []).append(index)
            continue
        seed_base = spec.seed.base if spec.seed.per_cell == "same" else spec.seed.base + index * spec.episodes
        cells.append(Cell(index, params, scenario, scenario_hash(scenario), seed_base, spec.episodes))
    if grouped:
        for (p, m), where in grouped.items():
            if len(where) == len(combos) or p.startswith(("set.", "base")):
                found.append((p, m))
            else:
                shown = "; ".join(f"cell {i} ({_label(params_of[i])})" for i in where[:3])
                more = f" and {len(where) - 3} more" if len(where) > 3 else ""
                found.append((p, f"{m} (in {shown}{more})" if keys else m))
        raise SweepError(found, source=label)
    seen: dict[str, int] = {}
    for c in cells:
        if c.scenario_hash in seen:
            found.append(
                ("grid", f"cells {seen[c.scenario_hash]} and {c.index} resolve to the same scenario")
            )
        seen.setdefault(c.scenario_hash, c.index)
    if found:
        raise SweepError(found, source=label)
    name = spec.name or name_hint or "sweep"
    return Sweep(name=name, description=spec.description, source=label, content=text, spec=spec, cells=cells)

"""Shared building blocks of the scenario models: number and point types, problem reporting.

All scenario models derive from :class:`StrictModel`, whose config is :data:`MODEL_CONFIG`: unknown
keys are an error, instances are immutable and every float must be finite. Numbers are *strict*:
YAML ``yes``/``"1.0"`` is not a number, but an integer is accepted wherever a float is expected.

Validators that find a semantic problem raise :func:`problems` — a pydantic custom error that
carries a list of ``(relative path, message)`` pairs, which the loader turns into path-named lines
of a :class:`~omniform.config.errors.ScenarioError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Strict, model_serializer
from pydantic_core import PydanticCustomError

MODEL_CONFIG = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class StrictModel(BaseModel):
    """Base of the scenario models (and the sweep's): their pydantic config is :data:`MODEL_CONFIG`."""

    model_config = MODEL_CONFIG


class DropNoneModel(StrictModel):
    """A :class:`StrictModel` whose dump leaves out the fields that are None (the options not given)."""

    @model_serializer(mode="wrap")
    def _drop_unset(self, handler: Any) -> Any:
        data = handler(self)
        if isinstance(data, dict):
            data = {k: v for k, v in data.items() if v is not None}
        return data


#: A finite real number; integers are accepted, booleans and strings are not.
Num = Annotated[float, Strict()]
#: An integer (booleans and floats are rejected).
Int = Annotated[int, Strict()]
#: A boolean (``true``/``false`` only; not 0/1 or strings).
Bool = Annotated[bool, Strict()]

#: Error type used for semantic problems found by validators.
PROBLEM_TYPE = "scenario_problem"

Problem = tuple[str, str]


def problems(items: Sequence[Problem]) -> PydanticCustomError:
    """Build the error a validator raises for one or more semantic problems.

    Each item is ``(relative_path, message)``; ``relative_path`` is appended to the location of
    the model that raised (``""`` for the model itself, ``"edges[2]"``, ``"min_speed"``, ...).
    """
    items = [(str(p), str(m)) for p, m in items]
    summary = "; ".join(f"{p}: {m}" if p else m for p, m in items)
    return PydanticCustomError(PROBLEM_TYPE, "{summary}", {"summary": summary, "problems": items})


def problem(path: str, message: str) -> PydanticCustomError:
    """Shorthand for :func:`problems` with a single item."""
    return problems([(path, message)])


def fmt_num(x: float) -> str:
    """Format a number compactly for messages (``2``, ``0.15``, ``1.2346``, ``1e+300``, and an
    integer too large for a float as ``1e+400``)."""
    if isinstance(x, int) and abs(x) >= 10**15:
        digits = str(abs(x))
        return f"{'-' if x < 0 else ''}{digits[0]}e+{len(digits) - 1}"
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return f"{x:.6g}"


def fmt_point(p: Sequence[float]) -> str:
    """Format a point for messages: ``(4, 7)``."""
    return "(" + ", ".join(fmt_num(v) for v in p) + ")"


def _point_before(value: Any) -> Any:
    """Check the outer shape of a point (a sequence of exactly two items) before item validation."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise PydanticCustomError(
            "point_type", "expected a point [x, y], got {got}", {"got": short_repr(value)}
        )
    if len(value) != 2:
        raise PydanticCustomError(
            "point_length",
            "expected a point [x, y] of 2 numbers, got {n}",
            {"n": f"{len(value)} item" + ("" if len(value) == 1 else "s")},
        )
    return tuple(value)


#: A 2D point ``[x, y]`` in metres (stored as a tuple of two finite floats).
Point = Annotated[tuple[Num, Num], BeforeValidator(_point_before)]


def _size_before(value: object) -> object:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or len(value) != 3:
        raise problem("", f"expected [length, width, height] in m, got {short_repr(value)}")
    return tuple(value)


#: Box extents (length along x, width along y, height) in m.
Size3 = Annotated[tuple[Num, Num, Num], BeforeValidator(_size_before)]


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr`` of a user value, shortened to ``limit`` characters for error messages.

    Built piece by piece and stopped once ``limit`` characters are written, so its cost is bounded
    by ``limit`` however large the value is (a YAML alias bomb expands to a structure whose full
    ``repr`` would never finish). The text is the start of ``repr(value)``, with ``...`` at the end
    when it was cut.
    """
    out: list[str] = []
    budget = limit + 1  # one character more than fits tells that the text was cut
    stack: list[Any] = [_Item(value)]
    while stack and budget > 0:
        item = stack.pop()
        piece = item.text if isinstance(item, _Text) else _open(item.value, stack)
        piece = piece[:budget]
        out.append(piece)
        budget -= len(piece)
    text = "".join(out)
    if len(text) > limit or stack:
        text = text[: limit - 3] + "..."
    return text


@dataclass(slots=True)
class _Item:
    """A value still to be written by :func:`short_repr`."""

    value: Any


@dataclass(slots=True)
class _Text:
    """Literal text (brackets, separators) still to be written by :func:`short_repr`."""

    text: str


def _open(value: Any, stack: list[Any]) -> str:
    """The opening text of ``value``; the rest of a container goes on ``stack`` (last item first)."""
    if type(value) in (list, tuple, dict):
        if isinstance(value, dict):
            parts: list[Any] = []
            for k, v in value.items():
                parts += [_Item(k), _Text(": "), _Item(v), _Text(", ")]
            close = "}"
        else:
            parts = []
            for v in value:
                parts += [_Item(v), _Text(", ")]
            close = "]" if isinstance(value, list) else ("," if len(value) == 1 else "") + ")"
        if parts:
            parts.pop()  # no separator after the last item
        stack.append(_Text(close))
        stack.extend(reversed(parts))
        return "{" if isinstance(value, dict) else "[" if isinstance(value, list) else "("
    if isinstance(value, str) and len(value) > 4 * 1024:
        return repr(value[: 4 * 1024])  # the first characters of a huge text are what is shown
    return repr(value)


def dist(a: Sequence[float], b: Sequence[float]) -> float:
    """Euclidean distance of two points."""
    return math.hypot(a[0] - b[0], a[1] - b[1])

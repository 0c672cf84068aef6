"""``ScenarioError`` and the translation of pydantic errors into path-named, one-line problems."""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Iterable, Sequence
from typing import Any

from pydantic import BaseModel, ValidationError

from .common import PROBLEM_TYPE, Problem, fmt_num, short_repr


class ScenarioError(Exception):
    """An invalid scenario. ``str(err)`` has one line per problem, each starting with its path.

    Attributes: ``problems`` (list of ``(path, message)``) and ``source`` (file or built-in name,
    or ``""``).
    """

    def __init__(self, problems: str | Sequence[Problem], source: str = "") -> None:
        if isinstance(problems, str):
            items: list[Problem] = [("", problems)]
        else:
            items = []
            for p in problems:
                if p not in items:
                    items.append((str(p[0]), str(p[1])))
        self.problems: list[Problem] = items
        self.source = source
        super().__init__("\n".join(f"{p}: {m}" if p else m for p, m in items))


# --------------------------------------------------------------------------------------------
# Walking the model schema along a location (used for "did you mean" and for overrides)


def unwrap(tp: Any) -> Any:
    """Strip ``Annotated`` and ``None`` from an annotation (``X | None`` -> ``X``)."""
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
            continue
        if origin is typing.Union or origin is types.UnionType:
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp


def model_of(tp: Any) -> type[BaseModel] | None:
    """The model class an annotation stands for, or ``None`` if it is not a model."""
    tp = unwrap(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return tp
    return None


def model_keys(model: type[BaseModel]) -> dict[str, Any]:
    """Map of the keys a model accepts in a file (aliases where set) to their annotations."""
    return {(f.alias or name): f.annotation for name, f in model.model_fields.items()}


def item_type(tp: Any, index: int) -> Any | None:
    """Annotation of item ``index`` of a list/tuple annotation, or ``None`` if not a sequence."""
    tp = unwrap(tp)
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is list and args:
        return args[0]
    if origin is tuple and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        return args[index] if 0 <= index < len(args) else None
    return None


def annotation_at(root: type[BaseModel], loc: Iterable[str | int]) -> Any | None:
    """Annotation found by following ``loc`` from model ``root`` (``None`` when it leads nowhere)."""
    tp: Any = root
    for part in loc:
        if isinstance(part, int):
            tp = item_type(tp, part)
        else:
            model = model_of(tp)
            if model is None:
                return None
            tp = model_keys(model).get(part)
        if tp is None:
            return None
    return tp


def unknown_key_message(key: str, valid: Sequence[str]) -> str:
    """``unknown key; did you mean 'x'?`` (nearest key by difflib) or a list of the valid keys."""
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean '{close[0]}'?"
    if not valid:
        return "unknown key (no keys are allowed here)"
    return "unknown key; valid keys are " + ", ".join(f"'{k}'" for k in valid)


# --------------------------------------------------------------------------------------------
# Formatting


def format_path(loc: Iterable[str | int]) -> str:
    """``('world', 'obstacles', 0, 'circle')`` -> ``world.obstacles[0].circle``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def join_path(base: str, rel: str) -> str:
    """Join a dotted path and a relative one (``a.b`` + ``[2]`` -> ``a.b[2]``)."""
    if not rel:
        return base
    if not base:
        return rel.lstrip(".")
    return base + rel if rel.startswith("[") else f"{base}.{rel}"


def _type_name(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


_BOUNDS = {
    "greater_than": (">", "gt"),
    "greater_than_equal": (">=", "ge"),
    "less_than": ("<", "lt"),
    "less_than_equal": ("<=", "le"),
}


def _message(err: Any) -> str:
    """One readable message for a pydantic error entry (without the path)."""
    kind = err["type"]
    value = err.get("input")
    ctx = err.get("ctx") or {}
    got = f"got {_type_name(value)} {short_repr(value)}" if value is not None else "got null"
    if kind == "missing":
        return "required field is missing"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"expected a mapping, {got}"
    if kind in ("float_type", "float_parsing"):
        return f"expected a number, {got}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected an integer, {got}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, {got}"
    if kind in ("string_type", "string_unicode"):
        return f"expected a string, {got}"
    if kind in ("list_type", "tuple_type", "iterable_type"):
        return f"expected a list, {got}"
    if kind == "finite_number":
        return f"must be a finite number, got {short_repr(value)}"
    if kind in _BOUNDS:
        sym, key = _BOUNDS[kind]
        bound = ctx.get(key)
        # an integer bound is shown exactly (2^62, not 4.61169e+18)
        shown = fmt_num(bound) if isinstance(bound, float) else str(bound)
        return f"must be {sym} {shown}, got {short_repr(value)}"
    if kind == "too_short":
        return f"needs at least {ctx.get('min_length')} items, got {ctx.get('actual_length')}"
    if kind == "too_long":
        return f"allows at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}, got {short_repr(value)}"
    msg = str(err.get("msg", kind))
    if msg.startswith(("Value error, ", "Assertion failed, ")):
        msg = msg.split(", ", 1)[1]
    return msg


def problems_from_validation_error(
    err: ValidationError, root: type[BaseModel], prefix: Sequence[str | int] = ()
) -> list[Problem]:
    """Translate a pydantic ``ValidationError`` of model ``root`` into ``(path, message)`` items."""
    out: list[Problem] = []
    for e in err.errors():
        loc = tuple(e["loc"])
        path = format_path((*prefix, *loc))
        if e["type"] == PROBLEM_TYPE:
            items = (e.get("ctx") or {}).get("problems") or [("", e.get("msg", ""))]
            out.extend((join_path(path, rel) or "scenario", msg) for rel, msg in items)
        elif e["type"] == "invalid_key":
            key_path = join_path(format_path((*prefix, *loc[:-1])), str(loc[-1]) if loc else "")
            out.append((key_path or "scenario", "unknown key; keys must be strings"))
        elif e["type"] == "extra_forbidden" and loc:
            parent = model_of(annotation_at(root, loc[:-1]))
            valid = list(model_keys(parent)) if parent is not None else []
            out.append((path, unknown_key_message(str(loc[-1]), valid)))
        else:
            out.append((path or "scenario", _message(e)))
    return out

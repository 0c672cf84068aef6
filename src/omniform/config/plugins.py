"""``plugins:`` of a scenario: Python files or modules imported before the scenario is validated.

A plugin registers parts (``omniform.register``: a controller, a sensing part, a plant, an obstacle
shape) so the scenario can name them. A file is given relative to the scenario file (or the current
directory for a scenario built in Python); a dotted name is imported as a module. Importing the same
plugin twice runs it once.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .common import Problem, short_repr

_LOADED: dict[str, Any] = {}
#: module names of plugin files start with this
PLUGIN_PREFIX = "omniform_plugin_"


def _module_name(path: Path) -> str:
    import hashlib

    digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    return f"{PLUGIN_PREFIX}{path.stem}_{digest}"


def _load_file(path: Path) -> None:
    name = _module_name(path)
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path.name}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise


def load_plugins(entries: Any, base: Path | None) -> tuple[list[str], list[Problem]]:
    """Import every plugin of ``entries`` (the raw ``plugins`` value).

    Returns:
        (the entries resolved: absolute file paths or module names, the problems found as
        ``(path, message)`` pairs naming ``plugins[i]``).
    """
    if entries is None:
        return [], []
    if not isinstance(entries, Sequence) or isinstance(entries, (str, bytes)):
        return [], [("plugins", f"expected a list of files or modules, got {short_repr(entries)}")]
    out: list[str] = []
    found: list[Problem] = []
    for k, entry in enumerate(entries):
        where = f"plugins[{k}]"
        if not isinstance(entry, str) or not entry.strip():
            found.append((where, f"expected a file path or module name, got {short_repr(entry)}"))
            continue
        is_file = entry.endswith(".py") or "/" in entry or "\\" in entry
        key = str(((base or Path.cwd()) / entry).resolve()) if is_file else entry
        if key in _LOADED:
            out.append(key)
            continue
        try:
            if is_file:
                path = Path(key)
                if not path.is_file():
                    found.append((where, f"no such plugin file {entry!r}"))
                    continue
                _load_file(path)
            else:
                importlib.import_module(entry)
        except Exception as err:  # a plugin is user code: any error it raises is reported, not raised
            last = traceback.extract_tb(err.__traceback__)[-1:] if err.__traceback__ else []
            at = f" (line {last[0].lineno})" if last else ""
            found.append((where, f"importing {entry!r} failed{at}: {type(err).__name__}: {err}"))
            continue
        _LOADED[key] = True
        out.append(key)
    return out, found

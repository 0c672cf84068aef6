"""omniform.config: scenario files (SPEC §3) — pydantic models, the loader and built-in scenarios.

Use :func:`load_scenario` (a built-in name or a YAML path, plus ``--set`` style overrides);
invalid input raises :class:`ScenarioError` with one path-named line per problem.
"""

from __future__ import annotations

from . import scenario as _scenario
from .scenario import *  # noqa: F403  (the public API is defined once, in scenario.py)

__all__ = _scenario.__all__

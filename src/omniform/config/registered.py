"""Scenario fields whose valid values are what the part registry holds (``core.registry``).

``controller.type``, ``sensing.mode`` and ``backend`` name registered parts, so a part registered
from a plugin (``plugins:`` of the scenario) is valid in YAML without touching the models here.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, Strict

from omniform.core import registry

from .common import problem


def sensing_modes() -> tuple[str, ...]:
    """The registered sensing modes a scenario may name (a backend's own form of a mode,
    ``<backend>-<mode>``, is chosen by the engine, not written in a scenario)."""
    plants = registry.names("plant")
    return tuple(n for n in registry.names("sensing") if not any(n.startswith(f"{p}-") for p in plants))


def _one_of(kind: str, choices: Any) -> Any:
    def check(value: str) -> str:
        have = choices()
        if value not in have:
            raise problem(
                "",
                f"unknown {kind} {value!r}; registered: {', '.join(have)} "
                "(a plugin of the scenario can register more, docs/architecture.md)",
            )
        return value

    return check


#: ``controller.type``: a registered controller
ControllerName = Annotated[
    str, Strict(), AfterValidator(_one_of("controller", lambda: registry.names("controller")))
]
#: ``sensing.mode``: a registered sensing part
SensingName = Annotated[str, Strict(), AfterValidator(_one_of("sensing mode", sensing_modes))]
#: ``backend``: a registered plant
BackendName = Annotated[str, Strict(), AfterValidator(_one_of("backend", lambda: registry.names("plant")))]

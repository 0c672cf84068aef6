"""Parts and obstacle shapes by name. Registering one is all it takes to use it from YAML.

Kinds: ``sensing``, ``controller``, ``plant`` (a backend's plant, the scenario's ``backend``) and
``shape`` (an obstacle shape key of ``world.obstacles``). A target is a factory, or the string
``"module:attribute"`` naming one, imported on first use (so a scenario that does not use a part
never imports it). Scenario validation reads :func:`names`, so ``controller.type: mine`` is valid
once ``register("controller", "mine", ...)`` ran — from a ``plugins:`` file of the scenario, say.

A controller is registered with its batch part (``Controller`` protocol, built from a ``Setup``)
and optionally with its per-robot law (``RobotLaw``, built as ``robot(scenario, i)``) for backends
that run robot by robot; one of the two is enough: a controller given only as a per-robot law runs
in the batch engines through :class:`omniform.control.per_robot.PerRobotController`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

Target = str | Callable[..., Any]
KINDS = ("sensing", "controller", "plant", "shape")


@dataclass
class Part:
    """A registered entry: ``batch`` builds the part from a ``Setup`` (for shapes: the shape's
    config model with a ``lower()`` into primitive obstacles); ``robot`` builds one robot's law
    (controllers only); ``doc`` is one line for listings."""

    batch: Target | None = None
    robot: Target | None = None
    doc: str = ""


_BUILTIN: dict[str, dict[str, Part]] = {
    "sensing": {
        "ideal": Part("omniform.simulation.sensors.ideal:IdealSensing", doc="exact local observations"),
        "lidar": Part(
            "omniform.simulation.sensors.lidar_sensing:LidarSensing", doc="simulated lidar + perception"
        ),
        "mujoco-lidar": Part(
            "omniform.simulation.mujoco.sensing:MujocoLidarSensing", doc="lidar rays cast in MuJoCo"
        ),
    },
    "controller": {
        "reactive": Part(
            "omniform.control.reactive.batch:ReactiveController",
            "omniform.control.reactive.agent:ReactiveAgent",
            "formation + PID group + diffusive avoidance (eqs. 3.2-3.11)",
        ),
        "dwa": Part(
            "omniform.control.dwa.batch:DWAController",
            "omniform.control.dwa.agent:DWAAgent",
            "formation + dynamic window for the centroid (eqs. 3.12-3.14)",
        ),
    },
    "plant": {
        "batch": Part("omniform.simulation.plants:KinematicPlant", doc="2D kinematic, velocity profile"),
        "mujoco": Part("omniform.simulation.mujoco.plant:MujocoPlant", doc="MuJoCo rigid bodies"),
    },
    "shape": {},
}
_REGISTRY: dict[str, dict[str, Part]] = {k: dict(v) for k, v in _BUILTIN.items()}


def _check_kind(kind: str) -> None:
    if kind not in _REGISTRY:
        raise ValueError(f"unknown part kind {kind!r}; expected one of {', '.join(KINDS)}")


def register(
    kind: str, name: str, target: Target | None = None, *, robot: Target | None = None, doc: str = ""
) -> None:
    """Make a part available by name.

    Args:
        kind: ``sensing``, ``controller``, ``plant`` or ``shape``.
        name: the name a scenario uses (``controller.type``, ``sensing.mode``, ``backend``, or an
            obstacle's shape key).
        target: the factory taking a ``Setup`` (or "module:attribute" naming one); for a shape its
            config model class (a pydantic model with ``lower() -> list[dict]``).
        robot: controllers only: the factory of one robot's law, ``robot(scenario, i) -> RobotLaw``.
        doc: one line shown in listings.

    Raises:
        ValueError: an unknown kind, or neither ``target`` nor ``robot`` given.
    """
    _check_kind(kind)
    if target is None and robot is None:
        raise ValueError(f"register({kind!r}, {name!r}) needs a target (or robot= for a controller)")
    if robot is not None and kind != "controller":
        raise ValueError("robot= is for controllers only")
    _REGISTRY[kind][name] = Part(target, robot, doc)


def register_shape(name: str, model: Any, doc: str = "") -> None:
    """Register an obstacle shape key: ``model`` is a pydantic model whose ``lower()`` returns the
    primitive obstacles it stands for (``[{"circle": ...}, {"polygon": ...}, ...]``)."""
    if name in ("circle", "polygon", "segment", "motion"):
        raise ValueError(f"{name!r} is a built-in obstacle key")
    register("shape", name, model, doc=doc)


def names(kind: str) -> tuple[str, ...]:
    """The registered names of ``kind``, sorted."""
    _check_kind(kind)
    return tuple(sorted(_REGISTRY[kind]))


def entry(kind: str, name: str) -> Part:
    """The registered :class:`Part` ``name`` of ``kind``.

    Raises:
        ValueError: nothing of that name, with the names available.
    """
    _check_kind(kind)
    table = _REGISTRY[kind]
    if name not in table:
        raise ValueError(f"no {kind} named {name!r}; available: {', '.join(sorted(table))}")
    return table[name]


def resolve(target: Target) -> Callable[..., Any]:
    """The callable a target names (imports ``module`` for a "module:attribute" string)."""
    if isinstance(target, str):
        module, attr = target.split(":")
        return getattr(importlib.import_module(module), attr)
    return target


def make_part(kind: str, name: str, setup: Any) -> Any:
    """Build the registered part ``name`` of ``kind`` for ``setup`` (a ``core.types.Setup``)."""
    part = entry(kind, name)
    if part.batch is None:
        # a controller given only as a per-robot law: every robot of every episode runs its own
        from omniform.control.per_robot import PerRobotController

        assert part.robot is not None  # register() refuses an entry with neither
        return PerRobotController(setup, resolve(part.robot))
    return resolve(part.batch)(setup)


def make_robot_law(scenario: Any, robot: int, **kwargs: Any) -> Any:
    """Robot ``robot``'s law for ``scenario.controller.type`` (a ``core.parts.RobotLaw``).

    Raises:
        ValueError: the controller is not registered, or has no per-robot law.
    """
    name = str(scenario.controller.type)
    part = entry("controller", name)
    if part.robot is None:
        have = [n for n, p in _REGISTRY["controller"].items() if p.robot is not None]
        raise ValueError(
            f"controller.type: {name} has no per-robot law (robot by robot backends such as the ROS 2 "
            f"agent need one); available: {', '.join(sorted(have))}"
        )
    return resolve(part.robot)(scenario, robot, **kwargs)


def snapshot() -> dict[str, dict[str, Part]]:
    """A copy of the whole registry (handed to worker processes, which start from the built-ins)."""
    return {k: dict(v) for k, v in _REGISTRY.items()}


def restore(table: dict[str, dict[str, Part]]) -> None:
    """Add the entries of a :func:`snapshot` (in a worker process)."""
    for kind, parts in table.items():
        _REGISTRY.setdefault(kind, {}).update(parts)

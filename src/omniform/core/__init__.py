"""omniform.core: the small typed core every layer imports (and that imports no layer).

* :mod:`.types` — what flows between the parts each step: the batch :class:`Observation`, one
  robot's :class:`RobotObservation`, :class:`Odometry`, :class:`GroundTruth`, the :class:`Setup` a
  part is built from, the :class:`Compiled` scenario arrays and the episode outcome codes.
* :mod:`.parts` — the part protocols: :class:`Sensing`, :class:`Controller`, :class:`Plant`, and
  :class:`RobotLaw` (one robot's controller, what the ROS 2 agent runs).
* :mod:`.registry` — parts and obstacle shapes by name: :func:`register`, :func:`make_part`,
  :func:`names`. Scenario validation reads it, so a registered part is valid in YAML.
* :mod:`.jit` — numba's on-disk cache kept in step with the package's compiled sources.
"""

from omniform.core.parts import Controller, Plant, RobotLaw, Sensing
from omniform.core.registry import Part, make_part, make_robot_law, names, register, register_shape
from omniform.core.types import (
    STATUS_NAMES,
    Compiled,
    GroundTruth,
    Observation,
    Odometry,
    RobotObservation,
    Setup,
    Status,
)

__all__ = [
    "STATUS_NAMES",
    "Compiled",
    "Controller",
    "GroundTruth",
    "Observation",
    "Odometry",
    "Part",
    "Plant",
    "RobotLaw",
    "RobotObservation",
    "Sensing",
    "Setup",
    "Status",
    "make_part",
    "make_robot_law",
    "names",
    "register",
    "register_shape",
]

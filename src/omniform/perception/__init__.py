"""omniform.perception: neighbours and obstacles from one robot's lidar scan (SPEC §1, §2).

The perception is compiled (numba) and written once: the simulators run it batched
(:class:`FastPerception`), a robot's own process one scan at a time (:class:`ScanPerception`).
Modules: ``lidar`` (the lidar's geometry), ``params`` (parameters, track states), ``clustering``,
``tracking``, ``obstacles`` (the stages), ``pipeline`` (the stages chained, per robot and batched),
``batch`` / ``single_scan`` (the two entry points), ``plot`` (a figure of one scan). The simulated
lidar that produces scans is :mod:`omniform.simulation.sensors.lidar`.

See docs/perception.md for frames, beam angles, units and the algorithm.
"""

from omniform.perception.batch import FastPerception
from omniform.perception.clustering import ScanError
from omniform.perception.lidar import LidarConfig, beam_angles
from omniform.perception.params import ClusterParams, NeighbourState, ObstacleParams, TrackerParams
from omniform.perception.single_scan import ScanPerception, ScanResult, compile_scan_perception

__all__ = [
    "ClusterParams",
    "FastPerception",
    "LidarConfig",
    "NeighbourState",
    "ObstacleParams",
    "ScanError",
    "ScanPerception",
    "ScanResult",
    "TrackerParams",
    "beam_angles",
    "compile_scan_perception",
]

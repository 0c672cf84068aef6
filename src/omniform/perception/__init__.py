"""omniform.perception: a simulated lidar and perception from one lidar scan (SPEC §1, §2).

See docs/perception.md for frames, beam angles, units and the algorithm.
"""

from omniform.perception.clustering import ScanError, cluster_scan, validate_scan, validate_scan_stats
from omniform.perception.fast_scan import ScanPerception, ScanResult, compile_scan_perception
from omniform.perception.lidar import LidarConfig, beam_angles, episode_seeds, scan, scan_world
from omniform.perception.neighbours import NeighbourEstimate, NeighbourState, NeighbourTracker
from omniform.perception.obstacles import ObstacleSet, detect_obstacles
from omniform.perception.pipeline import BatchPerception, Perception, perceive

__all__ = [
    "BatchPerception",
    "LidarConfig",
    "NeighbourEstimate",
    "NeighbourState",
    "NeighbourTracker",
    "ObstacleSet",
    "Perception",
    "ScanError",
    "ScanPerception",
    "ScanResult",
    "beam_angles",
    "cluster_scan",
    "compile_scan_perception",
    "detect_obstacles",
    "episode_seeds",
    "perceive",
    "scan",
    "scan_world",
    "validate_scan",
    "validate_scan_stats",
]

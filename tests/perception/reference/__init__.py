"""The numpy reference of the perception: readable, slow, and what the compiled product is checked
against (``tests/perception/test_batch.py``, ``test_single_scan.py``).

``clustering`` (validation with statistics, clusters), ``neighbours`` (the tracker), ``obstacles``
(the fitted shapes), ``pipeline`` (``perceive``, ``BatchPerception``, ``slot_in_shapes``). The
parameters, the track states and :class:`~omniform.perception.clustering.ScanError` are the
product's own (:mod:`omniform.perception`).
"""

from tests.perception.reference.clustering import cluster_scan, validate_scan, validate_scan_stats
from tests.perception.reference.neighbours import NeighbourTracker, fit_known_circle
from tests.perception.reference.obstacles import fit_obstacle
from tests.perception.reference.pipeline import BatchPerception, perceive, slot_in_shapes

__all__ = [
    "BatchPerception",
    "NeighbourTracker",
    "cluster_scan",
    "fit_known_circle",
    "fit_obstacle",
    "perceive",
    "slot_in_shapes",
    "validate_scan",
    "validate_scan_stats",
]

"""omniform.perception: a simulated lidar and perception from one lidar scan (SPEC §1, §2)."""

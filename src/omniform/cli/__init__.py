"""omniform.cli."""

"""omniform.metrics."""

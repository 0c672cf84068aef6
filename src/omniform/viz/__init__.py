"""omniform.viz."""

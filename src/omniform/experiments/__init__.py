"""omniform.experiments."""

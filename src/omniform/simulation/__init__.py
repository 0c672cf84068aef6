"""omniform.simulation."""

"""omniform.config."""

"""omniform.models."""

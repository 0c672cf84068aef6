"""omniform.world."""

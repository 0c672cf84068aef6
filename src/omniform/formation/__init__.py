"""omniform.formation."""

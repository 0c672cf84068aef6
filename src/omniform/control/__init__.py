"""omniform.control."""

"""omniform.control: the control laws, each robot from its local information (SPEC §1–2)."""

from omniform.simulation.cache import invalidate_stale_kernel_cache

# before any compiled law is loaded from numba's cache
invalidate_stale_kernel_cache()

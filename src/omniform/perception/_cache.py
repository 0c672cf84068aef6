"""Invalidate numba's on-disk cache of the compiled perception when one of its sources changes.

numba keys a cached function on its own source file only: ``fast.py`` calls the fits of
``fast_fit.py``, so an edited fit would otherwise keep running from a stale compiled kernel.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_DIR = Path(__file__).resolve().parent
SOURCES = ("fast.py", "fast_fit.py")


def invalidate_stale_perception_cache() -> None:
    """Delete cached builds of ``fast`` and ``fast_fit`` made from other sources (best effort)."""
    h = hashlib.sha256()
    for name in SOURCES:
        path = _DIR / name
        if path.exists():
            h.update(path.read_bytes())
    current = h.hexdigest()
    cache_dir = _DIR / "__pycache__"
    stamp = cache_dir / "fast.sources.sha256"
    try:
        if stamp.exists() and stamp.read_text().strip() == current:
            return
        cache_dir.mkdir(exist_ok=True)
        for name in SOURCES:
            for f in cache_dir.glob(f"{name[:-3]}.*.nb[ic]"):
                f.unlink()
        stamp.write_text(current)
    except OSError:
        return

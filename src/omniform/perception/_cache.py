"""Invalidate numba's on-disk cache of the compiled perception when one of its sources changes.

numba keys a cached function on its own source file only: ``fast.py`` calls the fits of
``fast_fit.py``, so an edited fit would otherwise keep running from a stale compiled kernel.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_DIR = Path(__file__).resolve().parent
SOURCES = ("fast.py", "fast_fit.py")


def invalidate_stale_cache(stems: tuple[str, ...], sources: tuple[str, ...], stamp: str) -> None:
    """Delete cached builds of the modules ``stems`` made from other ``sources`` (best effort).

    ``stamp`` names the file (``__pycache__/<stamp>.sources.sha256``) that remembers the sources'
    hash.
    """
    h = hashlib.sha256()
    for name in sources:
        path = _DIR / name
        if path.exists():
            h.update(path.read_bytes())
    current = h.hexdigest()
    cache_dir = _DIR / "__pycache__"
    stamp_file = cache_dir / f"{stamp}.sources.sha256"
    try:
        if stamp_file.exists() and stamp_file.read_text().strip() == current:
            return
        cache_dir.mkdir(exist_ok=True)
        for stem in stems:
            for f in cache_dir.glob(f"{stem}.*.nb[ic]"):
                f.unlink()
        stamp_file.write_text(current)
    except OSError:
        return


def invalidate_stale_perception_cache() -> None:
    """Delete cached builds of ``fast`` and ``fast_fit`` made from other sources (best effort)."""
    invalidate_stale_cache(tuple(name[:-3] for name in SOURCES), SOURCES, "fast")

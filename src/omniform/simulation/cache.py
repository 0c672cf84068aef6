"""Invalidate numba's on-disk cache of the batch kernel when any module it inlines changes.

numba keys a cached function on its own source file only, so an edited control law in
``control/reactive.py`` would otherwise keep running from a stale compiled kernel.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PKG = Path(__file__).resolve().parent.parent
DEPENDENCIES = (
    "simulation/kernel.py",
    "control/reactive.py",
    "control/params.py",
    "models/actuator.py",
    "world/geometry.py",
)


def fingerprint() -> str:
    """sha256 over the sources the kernel is compiled from."""
    h = hashlib.sha256()
    for rel in DEPENDENCIES:
        h.update((_PKG / rel).read_bytes())
    return h.hexdigest()


def invalidate_stale_kernel_cache() -> None:
    """Delete cached kernel builds made from other sources (best effort; read-only installs skip)."""
    cache_dir = _PKG / "simulation" / "__pycache__"
    stamp = cache_dir / "kernel.sources.sha256"
    current = fingerprint()
    try:
        if stamp.exists() and stamp.read_text().strip() == current:
            return
        cache_dir.mkdir(exist_ok=True)
        for f in cache_dir.glob("kernel.*.nb[ic]"):
            f.unlink()
        stamp.write_text(current)
    except OSError:
        return

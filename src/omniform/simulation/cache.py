"""Invalidate numba's on-disk cache of the simulation kernels when any module they inline changes.

numba keys a cached function on its own source file only, so an edited control law in
``control/reactive.py`` would otherwise keep running from a stale compiled kernel.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PKG = Path(__file__).resolve().parent.parent
DEPENDENCIES = (
    "simulation/kernel.py",
    "simulation/scoring.py",
    "simulation/stepper_kernels.py",
    "control/reactive.py",
    "control/reference.py",
    "control/params.py",
    "models/actuator.py",
    "world/geometry.py",
)
# cached builds compiled from the sources above (module name prefixes of the cache files)
CACHED = {"simulation": ("kernel", "scoring", "stepper_kernels"), "control": ("reactive", "reference")}


def fingerprint() -> str:
    """sha256 over the sources the kernels are compiled from."""
    h = hashlib.sha256()
    for rel in DEPENDENCIES:
        path = _PKG / rel
        if path.exists():
            h.update(path.read_bytes())
    return h.hexdigest()


def invalidate_stale_kernel_cache() -> None:
    """Delete cached kernel builds made from other sources (best effort; read-only installs skip)."""
    stamp = _PKG / "simulation" / "__pycache__" / "kernel.sources.sha256"
    current = fingerprint()
    try:
        if stamp.exists() and stamp.read_text().strip() == current:
            return
        for folder, modules in CACHED.items():
            cache_dir = _PKG / folder / "__pycache__"
            cache_dir.mkdir(exist_ok=True)
            for module in modules:
                for f in cache_dir.glob(f"{module}.*.nb[ic]"):
                    f.unlink()
        stamp.write_text(current)
    except OSError:
        return

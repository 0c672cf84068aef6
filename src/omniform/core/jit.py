"""numba's on-disk cache kept in step with the package's compiled sources.

numba keys a cached function on its own source file only: a kernel that inlines a law from another
file would keep running from a stale build after that law changed. :func:`invalidate_stale_cache`
hashes the code of every source file of the package that numba compiles (not its docstrings or
comments) and deletes every cached build when the hash changed since the builds were made. It runs
once, when :mod:`omniform` is imported. :func:`njit_borrowed` is the decorator of the hot per-robot
loops.
"""

from __future__ import annotations

import ast
import hashlib
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from numba import njit

F = TypeVar("F", bound=Callable[..., Any])

_PKG = Path(__file__).resolve().parent.parent
_STAMP = "numba.sources.sha256"


#: ``from omniform.a.b import x, y as z`` / ``import omniform.a.b``: the package modules a file reads
_IMPORT = re.compile(
    r"^\s*(?:from\s+omniform\.([\w.]+)\s+import\s+([\w\s,()]+)|import\s+omniform\.([\w.]+))", re.M
)


def compiled_sources() -> list[Path]:
    """The package's source files that define numba-compiled functions and the package modules
    they import (the index constants a kernel compiles in, e.g. ``control.params``), in a fixed
    order."""
    out = set()
    for path in sorted(_PKG.rglob("*.py")):
        try:
            text = path.read_text(encoding="utf-8")
        except OSError:
            continue
        if "@njit" not in text:
            continue
        out.add(path)
        for mod, names, plain in _IMPORT.findall(text):
            base = _PKG.joinpath(*(mod or plain).split("."))
            words = names.replace("(", " ").replace(")", " ").replace(",", " ").split()
            subs = [base / f"{w}.py" for w in words if w != "as"]
            out.update(c for c in (base.with_suffix(".py"), base / "__init__.py", *subs) if c.is_file())
    return sorted(out)


def _code(path: Path) -> bytes:
    """What of a source file the compiled code depends on: its syntax tree without docstrings
    (comments, blank lines and layout are not in it), or the raw bytes where it does not parse."""
    raw = path.read_bytes()
    try:
        tree = ast.parse(raw)
    except (SyntaxError, ValueError):
        return raw
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree).encode()


def fingerprint() -> str:
    """sha256 over the compiled sources: their paths and code (a docstring, a comment or the layout
    changed alone keeps the builds; numba itself recompiles a changed file's own functions)."""
    h = hashlib.sha256()
    for path in compiled_sources():
        h.update(str(path.relative_to(_PKG)).encode())
        h.update(_code(path))
    return h.hexdigest()


def invalidate_stale_cache() -> None:
    """Delete every cached numba build of the package made from other sources (best effort: a
    read-only install keeps its cache)."""
    stamp = _PKG / "core" / "__pycache__" / _STAMP
    current = fingerprint()
    try:
        if stamp.exists() and stamp.read_text().strip() == current:
            return
        for f in _PKG.rglob("__pycache__/*.nb[ic]"):
            f.unlink()
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(current)
    except OSError:
        return


def njit_borrowed(inline: str = "never") -> Callable[[F], F]:
    """``numba.njit`` for a hot function that allocates nothing and only borrows its arrays.

    Compiled without numba's reference counting: in the per-robot-step loops every array handed to
    a function, or sliced, otherwise costs two atomic reference-count updates, which in the fused
    kernel weighed as much as the arithmetic (the kernel ran at 0.55× with the law as one function;
    BENCHMARKS.md). Such a function must not create arrays (no ``np.zeros``, no ``copy()``); the
    caller owns every array it passes. ``inline="always"`` also inlines it into compiled callers.
    """
    return njit(cache=True, nogil=True, error_model="numpy", inline=inline, _nrt=False)  # type: ignore[call-overload]

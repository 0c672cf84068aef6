"""numba's cached builds are dropped when any compiled source of the package changes."""

from omniform.core import jit


def test_cache_is_dropped_when_a_compiled_source_changes(tmp_path, monkeypatch):
    for rel in ("simulation/kernel.py", "control/reactive/step.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("@njit\ndef f(): pass\n")
    (tmp_path / "config").mkdir()
    (tmp_path / "config/models.py").write_text("x = 1\n")  # not compiled: not part of the hash
    monkeypatch.setattr(jit, "_PKG", tmp_path)
    pyc = tmp_path / "simulation" / "__pycache__"
    jit.invalidate_stale_cache()
    pyc.mkdir(exist_ok=True)
    (pyc / "kernel.simulate_batch-1.py311.nbi").write_text("")
    jit.invalidate_stale_cache()  # same sources: kept
    assert (pyc / "kernel.simulate_batch-1.py311.nbi").exists()
    (tmp_path / "config/models.py").write_text("x = 2\n")
    jit.invalidate_stale_cache()  # a source numba does not compile: kept
    assert (pyc / "kernel.simulate_batch-1.py311.nbi").exists()
    (tmp_path / "control/reactive/step.py").write_text("@njit\ndef f(): return 1\n")
    jit.invalidate_stale_cache()  # a law the kernel inlines changed: dropped
    assert not (pyc / "kernel.simulate_batch-1.py311.nbi").exists()


def test_cache_is_dropped_when_a_module_of_constants_a_kernel_imports_changes(tmp_path, monkeypatch):
    """A kernel compiles in the index constants of the modules it imports (``control.safety.params``
    has no @njit of its own): renumbering them must drop the builds too, else a kernel reads a
    shifted parameter vector."""
    (tmp_path / "control/safety").mkdir(parents=True)
    (tmp_path / "control/safety/params.py").write_text("V_MAX, NORMALS = range(2)\n")
    (tmp_path / "control/safety/filter.py").write_text(
        "from omniform.control.safety import params as S\n\n@njit\ndef f(p): return p[S.NORMALS]\n"
    )
    (tmp_path / "viz").mkdir()
    (tmp_path / "viz/plot.py").write_text("x = 1\n")  # imported by nothing compiled
    monkeypatch.setattr(jit, "_PKG", tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in jit.compiled_sources()] == [
        "control/safety/filter.py", "control/safety/params.py",
    ]
    pyc = tmp_path / "control/safety/__pycache__"
    jit.invalidate_stale_cache()
    pyc.mkdir(exist_ok=True)
    (pyc / "filter.f-4.py311.nbi").write_text("")
    (tmp_path / "viz/plot.py").write_text("x = 2\n")
    jit.invalidate_stale_cache()
    assert (pyc / "filter.f-4.py311.nbi").exists()
    (tmp_path / "control/safety/params.py").write_text("V_MAX, INNER, NORMALS = range(3)\n")
    jit.invalidate_stale_cache()
    assert not (pyc / "filter.f-4.py311.nbi").exists()


def test_a_docstring_or_a_comment_alone_keeps_the_builds(tmp_path, monkeypatch):
    """Only the code counts: a kernel inlining a law whose docstring, comments or layout changed
    compiles to the same thing, so its build stays (numba recompiles the edited file's own
    functions by itself); a changed constant in the same file drops them."""
    law = tmp_path / "control/reactive/step.py"
    law.parent.mkdir(parents=True)
    law.write_text('"""The law."""\n\n@njit\ndef f(x):\n    """Twice x."""\n    return 2 * x\n')
    monkeypatch.setattr(jit, "_PKG", tmp_path)
    pyc = law.parent / "__pycache__"
    jit.invalidate_stale_cache()
    pyc.mkdir()
    build = pyc / "step.f-4.py311.nbi"
    build.write_text("")
    law.write_text(
        '"""The law, documented at length."""\n\n\n@njit  # a comment\ndef f(x):\n'
        '    """Twice x, as the thesis\' eq. 3.2 has it."""\n    return 2 * x  # and here\n'
    )
    jit.invalidate_stale_cache()
    assert build.exists()
    law.write_text('"""The law."""\n\n@njit\ndef f(x):\n    """Twice x."""\n    return 3 * x\n')
    jit.invalidate_stale_cache()
    assert not build.exists()
    # a file that does not parse counts by its bytes
    build.write_text("")
    law.write_text("@njit\ndef f(x) return\n")
    jit.invalidate_stale_cache()
    assert not build.exists()

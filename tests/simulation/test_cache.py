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

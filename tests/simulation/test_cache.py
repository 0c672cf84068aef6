"""The kernel cache is dropped when a source it is compiled from changes."""

from omniform.simulation import cache


def test_fingerprint_tracks_dependencies(tmp_path, monkeypatch):
    for rel in cache.DEPENDENCIES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x = 1\n")
    monkeypatch.setattr(cache, "_PKG", tmp_path)
    pyc = tmp_path / "simulation" / "__pycache__"
    cache.invalidate_stale_kernel_cache()
    (pyc / "kernel.simulate_batch-1.py311.nbi").write_text("")
    cache.invalidate_stale_kernel_cache()  # same sources: kept
    assert (pyc / "kernel.simulate_batch-1.py311.nbi").exists()
    (tmp_path / "control/reactive.py").write_text("x = 2\n")
    cache.invalidate_stale_kernel_cache()  # a dependency changed: dropped
    assert not (pyc / "kernel.simulate_batch-1.py311.nbi").exists()

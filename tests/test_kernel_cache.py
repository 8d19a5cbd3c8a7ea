"""The numba cache guard (spinewalk._kernel._cache): cached machine code survives while the
kernel's sources are unchanged and is deleted once any one of them changes, since numba itself
only checks each function's own file while the kernel inlines across files."""

import os
from pathlib import Path

import pytest

from spinewalk._kernel import _cache


def _kernel_like(tmp_path: Path) -> Path:
    folder = tmp_path / "kernel"
    (folder / "__pycache__").mkdir(parents=True)
    (folder / "layout.py").write_text("P_SIZE = 58\n")
    (folder / "run.py").write_text("from .layout import P_SIZE\n")
    return folder


def _cached(folder: Path) -> list[str]:
    for name in ("run.loop-10.py311.nbi", "run.loop-10.py311.1.nbc"):
        (folder / "__pycache__" / name).write_bytes(b"machine code")
    return sorted(p.name for p in (folder / "__pycache__").glob("*.nb?"))


def test_the_cache_of_unchanged_sources_is_kept(tmp_path):
    folder = _kernel_like(tmp_path)
    _cache.clear_stale(folder)  # first stamp
    kept = _cached(folder)
    assert _cache.clear_stale(folder) is False
    assert sorted(p.name for p in (folder / "__pycache__").glob("*.nb?")) == kept


def test_a_change_in_another_file_deletes_the_whole_cache(tmp_path):
    """run.py's cached loop inlines layout.py's slots: a new layout must drop it although run.py
    itself did not change (numba would reuse it)."""
    folder = _kernel_like(tmp_path)
    _cache.clear_stale(folder)
    _cached(folder)
    (folder / "layout.py").write_text("P_SIZE = 82\n")
    assert _cache.clear_stale(folder) is True
    assert not list((folder / "__pycache__").glob("*.nb?"))
    stamp = (folder / "__pycache__" / _cache.STAMP).read_text()
    assert stamp == _cache.sources_digest(folder)
    _cached(folder)  # compiled again: kept from now on
    assert _cache.clear_stale(folder) is False


def test_the_installed_kernel_is_stamped_with_its_own_sources():
    """After the package is imported, its kernel's stamp is the digest of its sources (so the
    cache in use was compiled from them, or is being compiled now)."""
    folder = Path(_cache.__file__).resolve().parent
    if os.environ.get("NUMBA_CACHE_DIR") or not os.access(folder, os.W_OK):
        pytest.skip("the guard leaves NUMBA_CACHE_DIR and read-only installs alone")
    stamp = folder / "__pycache__" / _cache.STAMP
    assert stamp.read_text() == _cache.sources_digest(folder)

"""Start-up: let numba find SciPy's BLAS without importing all of ``scipy.linalg``.

The first compiled call of a process, even one that only loads cached machine code, makes numba
load its implementation registries; one of them (``numba.np.arraymath``) checks that a BLAS is
there with ``import scipy.linalg.cython_blas``. Python imports a submodule's package first, and
``scipy.linalg/__init__`` imports most of SciPy's linear algebra and array-API layer: ~0.28 s of
the ~0.9 s that ``spinewalk simulate --json`` took (docs/benchmarks.md, "Start-up"). The
extension module itself loads in ~0.03 s.

:func:`preload_cython_blas` loads that extension module under its own name, from SciPy's
``linalg`` folder, before numba asks for it. It is the same module object that a later
``import scipy.linalg`` finds in ``sys.modules`` and keeps (Cython's ``cimport`` looks it up
there too), so numba's BLAS and LAPACK bindings and SciPy work as before; ``tests/test_startup.py``
checks both in one process. It does nothing where ``scipy.linalg`` is already loaded, and on any
surprise (another SciPy layout) it leaves the import to numba, which then takes the slow path.

``walker.py`` and ``interrupt.py``, the two kernel modules that every compiled module imports,
import this one, so it runs before any compiled call.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

NAMES = ("scipy.linalg.cython_blas", "scipy.linalg.cython_lapack")


class _ThenLink(importlib.abc.Loader):
    """``scipy.linalg``'s own loader, which also sets the preloaded modules as its attributes.

    Python sets a submodule as its package's attribute only when it imports the submodule; the
    preloaded ones were imported before their package, so ``scipy.linalg.cython_blas`` would
    otherwise be missing once ``scipy.linalg`` is imported.
    """

    def __init__(self, loader: importlib.abc.Loader):
        self._loader = loader

    def __getattr__(self, name: str):  # get_code, get_resource_reader, is_package, ...
        return getattr(self._loader, name)

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        self._loader.exec_module(module)
        for name in NAMES:
            if name in sys.modules:
                setattr(module, name.rpartition(".")[2], sys.modules[name])


class _LinkWhenImported(importlib.abc.MetaPathFinder):
    """Finds ``scipy.linalg`` (once) with the other finders and gives it :class:`_ThenLink`."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "scipy.linalg":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is not None and spec.loader is not None:
            spec.loader = _ThenLink(spec.loader)
        return spec


def preload_cython_blas() -> bool:
    """Load SciPy's ``cython_blas`` and ``cython_lapack`` without ``scipy.linalg``; True if done."""
    if "scipy.linalg" in sys.modules or any(name in sys.modules for name in NAMES):
        return False
    try:
        import scipy

        folder = Path(scipy.__file__).parent / "linalg"
        files = []
        for name in NAMES:
            found = [p for p in folder.glob(name.rpartition(".")[2] + ".*") if p.suffix in (".so", ".pyd")]
            if len(found) != 1:
                return False
            files.append(found[0])
        for name, file in zip(NAMES, files):
            spec = importlib.util.spec_from_file_location(name, file)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[name]
                raise
    except Exception:  # any other SciPy: numba's own import takes over (slower, same result)
        return False
    sys.meta_path.insert(0, _LinkWhenImported())
    return True


preload_cython_blas()

"""Start-up shortcut of ``_kernel/_startup.py``: SciPy's BLAS modules are loaded without all of
``scipy.linalg``, and numba's linear algebra and SciPy's still work in the same process.

The facts checked are independent of spinewalk: a solve must satisfy ``A x = b`` to round-off,
numba's and SciPy's results must agree, and the module a later ``import scipy.linalg`` finds must be
the very object numba bound to (so no extension module is loaded twice).
"""

import subprocess
import sys
import textwrap

CHECK = textwrap.dedent("""
    import sys
    import numpy as np
    import spinewalk as sw

    sw.simulate(t_end=0.5)
    assert "scipy.linalg.cython_blas" in sys.modules, "the run loaded no BLAS module"
    assert "scipy.linalg" not in sys.modules, "the run imported all of scipy.linalg"

    import numba

    @numba.njit(cache=False)
    def solve(a, b):
        return np.linalg.solve(a, b), a @ b, np.linalg.eigvalsh(a)

    rng = np.random.default_rng(7)
    a = rng.random((5, 5))
    a = a + a.T + 10 * np.eye(5)  # symmetric, well conditioned (cond < 3)
    b = rng.random(5)
    x, ab, eig = solve(a, b)
    assert np.allclose(a @ x, b, rtol=0, atol=1e-12)
    assert np.allclose(ab, np.dot(a, b), rtol=0, atol=1e-12)

    import scipy.linalg as L
    from scipy.linalg import cython_blas, cython_lapack

    assert L.cython_blas is sys.modules["scipy.linalg.cython_blas"] is cython_blas
    assert L.cython_lapack is sys.modules["scipy.linalg.cython_lapack"] is cython_lapack
    assert np.allclose(L.solve(a, b), x, rtol=0, atol=1e-12)
    assert np.allclose(L.eigvalsh(a), eig, rtol=0, atol=1e-12)
    assert np.allclose(L.blas.dgemm(1.0, a, a), a @ a, rtol=0, atol=1e-12)
    print("ok")
""")


def test_blas_preload_keeps_numba_and_scipy_linear_algebra_working():
    """Residual of A x = b below 1e-12 (cond(A) < 3, entries O(10)); numba and SciPy agree; the
    preloaded modules are scipy.linalg's attributes once it is imported."""
    done = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


def test_preload_steps_aside_when_scipy_linalg_is_loaded():
    """With scipy.linalg imported first, the shortcut does nothing (numba's import is a no-op)."""
    code = ("import scipy.linalg, sys; from spinewalk._kernel import _startup; "
            "print(_startup.preload_cython_blas(), "
            "any(type(f).__name__ == '_LinkWhenImported' for f in sys.meta_path))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False"]

"""Start-up: no compiled function from an older version of the kernel's sources.

numba caches each compiled function (``@njit(cache=True)``) in ``__pycache__`` beside its
module, and reuses it while that one module's file is unchanged (its time stamp and size). The
kernel's functions inline one another across modules (``inline='always'``, and every
``layout`` slot is a compile-time constant), so a function whose own file did not change can
hold the old code of another file that did: after a ``git pull`` or an upgrade in place, the run
loop would then read the model vector with the old slots and return wrong numbers, silently.

:func:`clear_stale` keeps a digest of all the kernel's sources in ``__pycache__`` and, when the
sources no longer match it, deletes the cached machine code (``*.nbi``, ``*.nbc``) before any
compiled module loads; numba then compiles afresh (a few minutes) and caches again. It does
nothing where the folder cannot be written (numba then caches in a per-user folder that this
does not see; set ``NUMBA_CACHE_DIR`` to a fresh folder after an upgrade there) or where
``NUMBA_CACHE_DIR`` is set (that folder is the user's to manage).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "kernel_sources.sha256"
CACHED = ("*.nbi", "*.nbc")


def sources_digest(folder: Path) -> str:
    """SHA-256 over the names and contents of the ``*.py`` files in ``folder``, in name order."""
    h = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        h.update(path.name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def clear_stale(folder: Path) -> bool:
    """Delete the numba cache in ``folder/__pycache__`` if ``folder``'s sources changed since
    it was stamped, and stamp it. Returns whether anything was deleted."""
    cache = folder / "__pycache__"
    stamp = cache / STAMP
    digest = sources_digest(folder)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        stale = [p for pattern in CACHED for p in cache.glob(pattern)]
        for p in stale:
            p.unlink(missing_ok=True)
        tmp = cache / f"{STAMP}.{os.getpid()}"
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:  # a read-only install: numba caches elsewhere (module docstring)
        return False
    return bool(stale)


def check() -> None:
    """:func:`clear_stale` on the kernel's own folder, unless NUMBA_CACHE_DIR is set."""
    if not os.environ.get("NUMBA_CACHE_DIR"):
        clear_stale(Path(__file__).resolve().parent)

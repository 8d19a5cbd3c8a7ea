"""Ctrl-C in compiled code: a poll the kernels call, and the Python side that turns it into a
``KeyboardInterrupt``.

Why a poll is needed, and why Ctrl-C used to crash: CPython's SIGINT handler (in C) only sets a
flag; the interpreter acts on it between bytecodes. Nopython code never looks at the flag, so a
run went on to its end, and then numba's wrapper boxed the returned arrays by calling a Python
helper (``numba.core.serialize._numba_unpickle``, once per returned array). That helper was the
first Python code to run, so the pending ``KeyboardInterrupt`` was raised inside it; numba's boxing
code does not expect it to fail and put the NULL results into the returned tuple: a
``SystemError`` chain in the best case, a segmentation fault (exit 139) in the CLI
(numba issue #2324).

The cure has two halves:

- :func:`interrupt_pending` (compiled) calls CPython's ``PyOS_InterruptOccurred()``, which says
  whether SIGINT arrived and clears the flag; the integrator polls it after every accepted step
  and returns ``INTERRUPTED``. Nopython code holds the GIL (the kernels are not ``nogil``), as that
  function needs. It answers 0 outside the main thread and where SIGINT is ignored, so such runs
  go on, as Python code would.
- :func:`call_deferring_sigint` (Python) wraps each kernel call: while the call runs, a Python-level
  SIGINT handler that only records the signal replaces the user's one, so that a second Ctrl-C
  arriving while numba boxes the results cannot raise inside ``_numba_unpickle``. Afterwards the
  user's handler is restored and, if the run was interrupted, the signal is re-delivered with
  ``signal.raise_signal`` so that whatever handler is installed runs (the default one raises
  ``KeyboardInterrupt``); if that handler returns, ``KeyboardInterrupt`` is raised anyway, since
  the run was cut short.

A dispatcher's first call in a process first loads its code (numba's cache) or compiles it, in
Python code; that is done as a step of its own (:func:`_load`) before the run, with the user's
handler left to act (a Ctrl-C there stops the load). Part of the load runs inside callbacks from
C (llvmlite's object cache), where Python prints the ``KeyboardInterrupt`` raised and drops it:
the load then went on and the run would have gone to its end. So a SIGINT that reached the
handler during the load raises ``KeyboardInterrupt`` once the load returns, before the run.
"""

from __future__ import annotations

import signal
import sys
import threading

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from . import _startup  # noqa: F401  (before the first compiled call: see _startup)


@intrinsic
def _py_os_interrupt_occurred(typingctx):
    """``int PyOS_InterruptOccurred(void)`` of the running interpreter, declared by name (no
    address is baked into the code, so ``cache=True`` keeps working)."""

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(32), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "PyOS_InterruptOccurred")
        return builder.call(fn, [])

    return types.int32(), codegen


@njit(cache=True)
def interrupt_pending():
    """True once after each SIGINT that reached the main thread (it clears the flag)."""
    return _py_os_interrupt_occurred() != 0


class _Recorder:
    """A SIGINT handler that counts, installed while a kernel runs; with ``delegate``, it also
    calls that handler (the user's), as while a kernel's code loads."""

    def __init__(self, delegate=None) -> None:
        self.count = 0
        self.delegate = delegate

    def __call__(self, signum, frame) -> None:
        self.count += 1
        if self.delegate is not None:
            self.delegate(signum, frame)


def call_deferring_sigint(kernel, *args):
    """``kernel(*args)`` with SIGINT recorded instead of handled while it runs.

    Returns (result, n_late): n_late counts the SIGINTs that the kernel did not see itself (they
    arrived while its results were boxed). Outside the main thread, or where SIGINT is ignored or
    left to the OS (SIG_IGN, SIG_DFL), the handler is left alone and n_late is 0. ``kernel`` is a
    numba dispatcher called with the same argument types each time (a call that must compile a
    new signature would hold back a SIGINT that arrives while it compiles until the run's end);
    its first call in a process loads its code first (:func:`_load`), where a SIGINT raises
    ``KeyboardInterrupt``.
    """
    current = None
    if threading.current_thread() is threading.main_thread():
        current = signal.getsignal(signal.SIGINT)
    if not callable(current):
        return kernel(*args), 0
    if not getattr(kernel, "signatures", True):
        _load(kernel, args, current)
    recorder = _Recorder()
    signal.signal(signal.SIGINT, recorder)
    try:
        result = kernel(*args)
    finally:
        signal.signal(signal.SIGINT, current)
    return result, recorder.count


def _load(kernel, args, handler) -> None:
    """Load (from numba's cache) or compile ``kernel``'s code for ``args``' types, without
    running it, with ``handler`` acting on SIGINT and each SIGINT counted. A SIGINT whose handler
    ran and yet the load returned (the ``KeyboardInterrupt`` was dropped inside a callback from
    C, or the handler only records) raises ``KeyboardInterrupt`` here: the run does not start.
    Once a SIGINT arrived, what Python reports as unraisable during the load (the
    ``KeyboardInterrupt`` dropped in a callback, an error of a finalizer it cut short) is not
    printed: it is the interrupt, raised here."""
    watcher = _Recorder(delegate=handler)
    unraisable = sys.unraisablehook

    def hook(what) -> None:
        if not watcher.count:
            unraisable(what)

    sys.unraisablehook = hook
    signal.signal(signal.SIGINT, watcher)
    try:
        # The call's own signature, the defaulted parameters as Omitted (numba's own folding).
        given = tuple(kernel.typeof_pyval(a) for a in args)
        kernel.compile(kernel.fold_argument_types(given, {})[1])
    finally:
        signal.signal(signal.SIGINT, handler)
        sys.unraisablehook = unraisable
    if watcher.count:
        raise KeyboardInterrupt


def redeliver_sigint() -> None:
    """After an interrupted kernel call: run the installed SIGINT handler (the default one raises
    ``KeyboardInterrupt``), then raise ``KeyboardInterrupt`` if it returned."""
    if threading.current_thread() is threading.main_thread() and callable(
            signal.getsignal(signal.SIGINT)):
        signal.raise_signal(signal.SIGINT)
    raise KeyboardInterrupt

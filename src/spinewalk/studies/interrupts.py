"""Ctrl-C in batches of runs: telling an interrupt from an error, and shielding a cleanup.

An interrupt is never a result. Python raises KeyboardInterrupt in the main thread; but one that
arrives while compiled (numba) code runs can come out of the dispatcher as a SystemError
("returned a result with an exception set") whose cause is the KeyboardInterrupt, and an
``except Exception`` meant for failed runs would record it as an error. :func:`is_interrupt`
tells them apart, :func:`clean_interrupts` turns such exceptions back into a plain
KeyboardInterrupt.
"""

from __future__ import annotations

import contextlib
import signal
import threading


def is_interrupt(err: BaseException) -> bool:
    """A KeyboardInterrupt, or an exception raised because of one (numba's dispatcher wraps an
    interrupt that arrives in compiled code in a SystemError whose cause is the interrupt)."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def raise_if_interrupt(err: BaseException) -> None:
    """In an ``except Exception`` clause: re-raise an interrupt as a plain KeyboardInterrupt, so
    that it never becomes an "error" result."""
    if is_interrupt(err):
        raise KeyboardInterrupt from None


@contextlib.contextmanager
def clean_interrupts():
    """Inside: any exception caused by Ctrl-C comes out as a plain KeyboardInterrupt (for library
    functions that call compiled code in this process, e.g. a continuation)."""
    try:
        yield
    except Exception as err:
        raise_if_interrupt(err)
        raise


def main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _noting_sigint(raise_it: bool, install: bool):
    """While inside (main thread, ``install``), a SIGINT handler that notes each Ctrl-C in the
    ``yield``ed one-element list and, with ``raise_it``, raises KeyboardInterrupt."""
    noted = [False]
    if not (install and main_thread()):
        yield noted
        return

    def handler(signum, frame):
        noted[0] = True
        if raise_it:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield noted
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def sigint_noted():
    """While inside, Ctrl-C still raises KeyboardInterrupt but is also noted, so that an interrupt
    that code below swallows (or wraps) is still seen: ``yield``s a one-element list, True once a
    SIGINT arrived. Only with Python's default handler, and only in the main thread."""
    default = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with _noting_sigint(raise_it=True, install=default) as noted:
        yield noted


@contextlib.contextmanager
def sigint_deferred():
    """While inside (stopping workers, closing), Ctrl-C is noted, not raised: a second Ctrl-C
    cannot break the cleanup half-way. ``yield``s a one-element list, True if one came."""
    with _noting_sigint(raise_it=False, install=True) as noted:
        yield noted


@contextlib.contextmanager
def sigint_held():
    """While inside, a Ctrl-C waits, then comes as KeyboardInterrupt on leaving: for steps that
    must not be cut in two, like starting a worker process (a pool interrupted there loses track
    of the process it started). A Python signal handler, not a blocked signal mask: Python runs
    its handlers in the main thread whichever thread the signal reached."""
    with sigint_deferred() as noted:
        yield
    if noted[0]:
        raise KeyboardInterrupt

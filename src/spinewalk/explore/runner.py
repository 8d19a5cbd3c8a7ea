"""Runs for the explorer in a worker process, so that a run that takes too long is cut off.

The compiled kernels cannot be stopped from another thread (their interrupt poll answers only
SIGINT in the main thread, ``_kernel/interrupt.py``), and a web server must never block for ever or
die on a user's input. So each run goes to one worker process (spawned once, kernels warm): the
server waits at most ``timeout_s`` for its answer, and kills and restarts the worker when the run
is longer. A :class:`~spinewalk.model.params.ParameterError` in the worker comes back as one;
any other exception comes back as a :class:`RunFailed` with its text.

Only the kernel's raw output (:class:`~spinewalk.simulate.RawRun`, plain arrays) crosses the pipe;
the :class:`~spinewalk.simulate.Trajectory` is rebuilt around it here, so that everything the
explorer shows is what ``simulate()`` gives for the same parameters.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from typing import Any

from ..model.params import Config, ParameterError

DEFAULT_TIMEOUT_S = 10.0  # a run of the default design takes ~20 ms; 10 s is a runaway request
#: A limit cycle's first search in a fresh cache compiles the variational kernels (minutes on
#: 2 cores; docs/benchmarks.md); later ones take about a second.
DEFAULT_CYCLE_TIMEOUT_S = 300.0
_START_TIMEOUT_S = 120.0  # the worker's imports and numba cache load (a cold compile: ~20 s)


class RunTimeout(RuntimeError):
    """A run cut off because it took longer than its time limit."""


class RunFailed(RuntimeError):
    """A run that raised an unexpected exception in the worker (its text is the message)."""


def _work(kind: str, config: Config, options: dict[str, Any]) -> Any:
    if kind == "ping":
        return "pong"
    if kind == "simulate":
        from ..simulate import simulate

        traj = simulate(config, state=options.get("state"))
        return traj.start, traj.raw
    if kind == "cycle":
        from ..analysis.cycles import limit_cycle
        from ..simulate import simulate

        cycle = limit_cycle(config, options.get("period", 1))
        # One period of the cycle, from its fixed point, for the phase plane.
        one = simulate(config.replace(t_end=cycle.cycle_time_s), state=cycle.state)
        return cycle, one.start, one.raw
    raise ValueError(f"unknown job {kind!r}")


def _serve(conn) -> None:  # pragma: no cover - runs in the worker process
    from ..simulate import simulate

    simulate(t_end=0.05)  # load (or, in a fresh cache, compile) the kernels before the first job
    conn.send(("ok", "ready"))
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        try:
            conn.send(("ok", _work(*job)))
        except ParameterError as err:
            conn.send(("bad", str(err)))
        except Exception as err:  # noqa: BLE001 - any failure is reported, the worker lives on
            conn.send(("failed", f"{type(err).__name__}: {err}"))


class Runner:
    """One worker process for simulations and limit cycles, each call cut off at its limit."""

    def __init__(self, timeout_s: float = DEFAULT_TIMEOUT_S,
                 cycle_timeout_s: float = DEFAULT_CYCLE_TIMEOUT_S) -> None:
        self.timeout_s = timeout_s
        self.cycle_timeout_s = cycle_timeout_s
        self._lock = threading.Lock()
        self._proc = None
        self._conn = None
        self._ready = False

    def start(self) -> None:
        """Spawn the worker now (it loads the kernels while the page loads)."""
        with self._lock:
            self._spawn()

    def _spawn(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        ctx = mp.get_context("spawn")  # never fork a process that runs a web server's threads
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child,), daemon=True, name="spinewalk-run")
        self._proc.start()
        child.close()
        self._ready = False

    def _kill(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join(5)
        self._proc = self._conn = None
        self._ready = False

    def close(self) -> None:
        with self._lock:
            self._kill()

    def _call(self, kind: str, config: Config, options: dict[str, Any], timeout_s: float) -> Any:
        with self._lock:
            self._spawn()
            if not self._ready:
                if not self._conn.poll(_START_TIMEOUT_S):
                    self._kill()
                    raise RunFailed("the simulation worker did not start")
                self._conn.recv()
                self._ready = True
            t0 = time.perf_counter()
            self._conn.send((kind, config, options))
            if not self._conn.poll(timeout_s):
                self._kill()
                self._spawn()  # warm again for the next request
                raise RunTimeout(f"the run was cut off after {time.perf_counter() - t0:.3g} s "
                                 f"(limit {timeout_s:g} s; spinewalk explore --timeout S): "
                                 f"lower t_end or output_rate")
            try:
                status, payload = self._conn.recv()
            except EOFError:
                self._kill()
                raise RunFailed("the simulation worker died during the run") from None
        if status == "bad":
            raise ParameterError(payload)
        if status == "failed":
            raise RunFailed(payload)
        return payload

    def simulate(self, config: Config, state=None, timeout_s: float | None = None):
        """``simulate(config)`` run in the worker: the same Trajectory, cut off at the limit."""
        from ..simulate import Trajectory

        start, raw = self._call("simulate", config, {"state": state},
                                self.timeout_s if timeout_s is None else timeout_s)
        return Trajectory(config, start, raw)

    def cycle(self, config: Config, period: int = 1, timeout_s: float | None = None):
        """``limit_cycle(config, period)`` and the Trajectory of one period from its fixed
        point, run in the worker."""
        from ..simulate import Trajectory

        cycle, start, raw = self._call("cycle", config, {"period": period},
                                       self.cycle_timeout_s if timeout_s is None else timeout_s)
        return cycle, Trajectory(cycle.config.replace(t_end=cycle.cycle_time_s), start, raw)

"""The ask-and-tell driver of :func:`.study.optimize` (:class:`Driver`) and what it returns
(:class:`SearchResult`), on Optuna's public interface: ``study.ask()``, ``trial.suggest_*``,
``trial.set_user_attr``, ``study.tell(trial, values, state=...)``, trials named by ``number``.

The driver asks Optuna's sampler for trials as the workers want work (``map_blocks`` draws its
tasks lazily: about two per worker in flight), each trial one design evaluated in a worker
(:func:`.objectives.evaluate`: one ``simulate()``, plus the gait analysis or bisection of the
derived objectives), and tells each result as it comes back. The number of trials asked for is
the study's total: each process asks only while ``complete + running < n_trials``, the count read
at most ``BUDGET_S`` ago and at every ask for the last ``EXACT_BELOW`` (a shared study may end a
trial or two past it). Dead processes' trials are failed and retried (:mod:`.storage`).
"""

from __future__ import annotations

import functools
import itertools
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ..studies.executors import MAX_TRIES, Task
from ..studies.interrupts import raise_if_interrupt, sigint_held
from .objectives import Plan
from .storage import Heartbeat, describe, release

if TYPE_CHECKING:
    from .study import Search

log = logging.getLogger(__name__)

POLL_S = 1.0  # while other processes' trials run, look again this often
BUDGET_S = 0.5  # how stale the driver's count of the study's trials may be (see Budget)
EXACT_BELOW = 16  # ... except near the end: with fewer trials left, it is read at every ask


# ---- the result ---------------------------------------------------------------------------------


@dataclass
class SearchResult:
    """What :func:`.study.optimize` did and found. ``best``: the best feasible trials (one for a single
    objective; the Pareto front for several), each ``{number, params, values, measures}``."""

    study_name: str
    storage: str
    search: Search
    sampler: str
    best: list[dict[str, Any]]
    n_trials: int  # complete trials in the study
    n_feasible: int
    n_failed: int  # trials in state FAIL (an error, or a dead process's, retried)
    n_new: int  # trials this call completed
    executor: str
    wall_time_s: float
    optuna_time_s: float  # in Optuna's ask, tell and attributes (the driver's own cost)
    study: Any = field(repr=False, default=None)

    def to_dict(self) -> dict[str, Any]:
        return {"best": self.best, "n_trials": self.n_trials, "n_feasible": self.n_feasible,
                "n_failed": self.n_failed, "n_new": self.n_new, "study": self.study_name,
                "storage": self.storage, "sampler": self.sampler,
                "objectives": [o.spec() for o in self.search.plan.objectives],
                "constraints": [c.spec() for c in self.search.plan.constraints],
                "space": [d.spec() for d in self.search.space], "base": self.search.base,
                "executor": self.executor, "wall_time_s": self.wall_time_s,
                "optuna_time_s": self.optuna_time_s}


def best_trials(study, search: Search) -> list[dict[str, Any]]:
    """The best feasible trials: one (single objective) or the feasible Pareto front."""
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
            if t.user_attrs.get("spinewalk", {}).get("feasible")]
    objectives = search.plan.objectives
    if not done:
        return []
    if len(objectives) == 1:
        sign = 1 if objectives[0].direction == "max" else -1
        chosen = [max(done, key=lambda t: (sign * t.values[0], -t.number))]
    else:
        signs = [1 if o.direction == "max" else -1 for o in objectives]

        def dominates(a, b) -> bool:
            pa = [s * v for s, v in zip(signs, a.values)]
            pb = [s * v for s, v in zip(signs, b.values)]
            return all(x >= y for x, y in zip(pa, pb)) and pa != pb

        front = sorted((t for t in done if not any(dominates(o, t) for o in done)),
                       key=lambda t: t.number)
        seen: set = set()
        chosen = []
        for t in front:  # a design asked twice (NSGA-II's children can repeat one) counts once
            key = tuple(sorted(t.params.items()))
            if key not in seen:
                seen.add(key)
                chosen.append(t)
        chosen.sort(key=lambda t: [-s * v for s, v in zip(signs, t.values)])
    return [{"number": t.number, "params": dict(t.params), "values": list(t.values),
             "measures": t.user_attrs["spinewalk"].get("measures", {})} for t in chosen]


# ---- the driver ---------------------------------------------------------------------------------


def run_trial(evaluator: Callable, base: dict, params: dict, plan: Plan) -> dict[str, Any]:
    """One trial in a worker: ``evaluator(base, params, plan)``, an exception as ``{"error"}``."""
    try:
        return evaluator(base, params, plan)
    except Exception as err:  # noqa: BLE001 - the trial is told failed, the study goes on
        raise_if_interrupt(err)
        return {"error": f"{type(err).__name__}: {err}"}


class Budget:
    """Trials still to ask for: ``n_trials`` less the study's complete and running ones, read
    again at most every ``BUDGET_S`` (reading costs a query per ask otherwise) and at every ask
    for the last ``EXACT_BELOW``, less those asked here since."""

    def __init__(self, count: Callable[..., int], n_trials: int):
        from optuna.trial import TrialState

        self.count = count
        self.n_trials = n_trials
        self.left = 0
        self.read = -math.inf
        self._asked = (TrialState.COMPLETE, TrialState.RUNNING)

    def take(self) -> bool:
        """Whether one more trial may be asked for (and if so, count it asked)."""
        if self.left <= EXACT_BELOW or time.perf_counter() - self.read > BUDGET_S:
            self.left = self.n_trials - self.count(*self._asked)
            self.read = time.perf_counter()
        if self.left <= 0:
            return False
        self.left -= 1
        return True


class Driver:
    """One :func:`.study.optimize` call on an opened study, through Optuna's public ask-and-tell.

    Its parts: the **study** (its storage and sampler: ``ask``, ``tell``, the counts of its
    trials and the :class:`Budget` of asks), the **heartbeat** of the trials in flight
    (:class:`.storage.Heartbeat`), the **evaluation pool** (the executor: its ``map_blocks``
    draws trials as workers want work, or :func:`in_rounds` for a seeded study on several
    workers) and the **reporting** (``on_trial`` after each told trial, the time spent in
    Optuna, the :class:`SearchResult`).
    """

    def __init__(self, study, store, search: Search, n_trials: int, *, sampler_name: str,
                 storage_url: str | None, executor, round_size: int | None,
                 evaluator: Callable, stale_after_s: int,
                 on_trial: Callable[[int, int, dict], None] | None = None):
        self.study, self.store, self.search = study, store, search
        self.n_trials = n_trials
        self.sampler_name, self.storage_url = sampler_name, storage_url
        self.executor, self.round_size = executor, round_size
        self.evaluator, self.stale_after_s, self.on_trial = evaluator, stale_after_s, on_trial
        self.base = dict(search.base)
        self.heart = Heartbeat(store, study, stale_after_s)
        self.budget = Budget(self.count, n_trials)
        self.in_flight: dict[int, Any] = {}  # trial number -> the Trial asked
        self.optuna_s = 0.0  # in Optuna's ask, tell and attributes (the driver's own cost)
        self.n_new = 0  # trials this call completed
        self.done_before = 0  # complete trials before this call (progress counts from there)

    def run(self) -> SearchResult:
        """Fail dead processes' trials, then ask, evaluate and tell rounds of trials until the
        study holds ``n_trials`` complete ones (waiting while other processes' trials hold the
        rest); on any exit by an exception (Ctrl-C), fail the trials in flight for retry."""
        from optuna.trial import TrialState

        t0 = time.perf_counter()
        self.done_before = self.count(TrialState.COMPLETE)
        with self.heart.running(), self.executor:
            try:
                self.heart.fail_stale()
                failed_at_start = self.count(TrialState.FAIL)
                while self.count(TrialState.COMPLETE) < self.n_trials:
                    completed = self.run_round()
                    if self.count(TrialState.FAIL) - failed_at_start >= self.n_trials:
                        break  # a study whose every trial raises must still end
                    if not completed and self.count(TrialState.COMPLETE) < self.n_trials:
                        self.wait_for_others()
            except BaseException:
                self.heart.fail_now(list(self.in_flight.values()))
                raise
        return self.result(time.perf_counter() - t0)

    # ---- the study -----------------------------------------------------------------------------

    def count(self, *states) -> int:
        return len(self.study.get_trials(deepcopy=False, states=states))

    def asks(self) -> Iterator[Task]:
        """A task per trial asked, while the budget lasts (the pool draws them lazily)."""
        while True:
            t = time.perf_counter()
            if not self.budget.take():
                self.optuna_s += time.perf_counter() - t
                return
            with sigint_held():  # a Ctrl-C waits until the trial is known here (to fail it)
                trial = self.study.ask()
                self.in_flight[trial.number] = trial
                self.heart.beat(trial.number)
                values = {d.name: d.suggest(trial) for d in self.search.space}
            self.optuna_s += time.perf_counter() - t
            yield Task(trial.number, (self.evaluator, self.base, values, self.search.plan))

    def tell(self, task: Task, result: dict[str, Any]) -> None:
        """Tell a trial's result (its values, or failed with its error) and report progress."""
        t = time.perf_counter()
        with sigint_held():  # told and forgotten here together, or neither
            self._tell(self.in_flight[task.key], result)
        self.optuna_s += time.perf_counter() - t
        if self.on_trial is not None:
            self.on_trial(self.done_before + self.n_new, self.n_trials, result)

    def _tell(self, trial, result: dict[str, Any]) -> None:
        import optuna
        from optuna.trial import TrialState

        try:
            if "error" in result:
                log.warning("trial %d failed: %s", trial.number, result["error"])
                trial.set_user_attr("spinewalk", {"error": result["error"]})
                self.study.tell(trial, state=TrialState.FAIL)
            else:
                trial.set_user_attr("spinewalk", result)
                self.study.tell(trial, result["values"])
                self.n_new += 1
        except RuntimeError as err:
            # The grid sampler calls study.stop() once the grid is done, which Optuna refuses
            # outside study.optimize - after storing the trial (tell's `finally`).
            if "Study.stop" not in str(err):
                raise
        except optuna.exceptions.UpdateFinishedTrialError:
            log.warning("trial %d was failed as stale by another process (no heartbeat for "
                        "%d s); its retry runs again", trial.number, self.stale_after_s)
        del self.in_flight[trial.number]
        self.heart.done(trial.number)

    def give_up(self, number: int) -> None:
        """Fail a trial whose worker died MAX_TRIES times: the design is given up, not retried."""
        from optuna.trial import TrialState

        trial = self.in_flight.pop(number)
        self.heart.done(number)
        trial.set_user_attr("spinewalk", {"error": f"its worker process died {MAX_TRIES} times"})
        self.study.tell(trial, state=TrialState.FAIL)

    # ---- the evaluation pool -------------------------------------------------------------------

    def run_round(self) -> int:
        """Trials asked, evaluated and told until the budget is spent; how many completed."""
        before = self.n_new
        if self.round_size is None:
            given_up = self.executor.map_blocks(run_trial, self.asks(), self.tell)
        else:
            given_up = in_rounds(self.executor, self.asks, self.tell, self.round_size)
        for number in given_up:
            self.give_up(number)
        return self.n_new - before

    def wait_for_others(self) -> None:
        """Other processes' trials (or dead ones not stale yet) hold the rest: look again."""
        time.sleep(POLL_S)
        self.heart.fail_stale()

    # ---- reporting -----------------------------------------------------------------------------

    def result(self, wall_time_s: float) -> SearchResult:
        from optuna.trial import TrialState

        complete = self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        release(self.store)
        feasible = sum(bool(t.user_attrs.get("spinewalk", {}).get("feasible")) for t in complete)
        return SearchResult(self.study.study_name, describe(self.storage_url), self.search,
                            self.sampler_name, best_trials(self.study, self.search),
                            len(complete), feasible, self.count(TrialState.FAIL), self.n_new,
                            self.executor.name, wall_time_s, self.optuna_s, self.study)


def _keep(done: dict, task: Task, result: Any) -> None:
    done[task.key] = (task, result)


def in_rounds(executor, tasks: Callable[[], Any], tell: Callable[[Task, Any], None],
              size: int):
    """Trials asked ``size`` at a time and told in the order they were asked once the whole
    round has finished (a seeded study on several workers): the sampler then sees the same
    history whatever order the workers finish in, so the study asks the same designs every
    time. Yields the keys of the tasks given up, as ``map_blocks`` returns them."""
    while batch := list(itertools.islice(tasks(), size)):
        done: dict[int, tuple[Task, Any]] = {}
        given_up = executor.map_blocks(run_trial, batch, functools.partial(_keep, done))
        for key in sorted(done):
            tell(*done[key])
        yield from given_up


__all__ = ["BUDGET_S", "EXACT_BELOW", "POLL_S", "Budget", "Driver", "SearchResult", "best_trials",
           "in_rounds", "run_trial"]

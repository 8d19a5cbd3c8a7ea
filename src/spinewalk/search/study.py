"""``optimize()``: an Optuna study of walker designs, its trials run through the executor layer.

The driver asks Optuna's sampler for trials as the workers want work (``map_blocks`` draws its
tasks lazily: about two per worker in flight), each trial one design evaluated in a worker
(:func:`.objectives.evaluate`: one ``simulate()``, plus the gait analysis or bisection of the
derived objectives), and tells each result as it comes back. The study is the storage's: the
number of trials asked for is the study's total, so rerunning the same call continues it until
it holds ``n_trials`` complete trials, and several processes on one study share its work (each
asks only while ``complete + running < n_trials``, the count read at most ``BUDGET_S`` ago and
at every ask for the last ``EXACT_BELOW``: a shared study may end a trial or two past it).
Dead processes' trials are failed and retried (:mod:`.storage`).

A study records what it searches in its user attribute ``spinewalk_search`` (the space, the
objectives and constraints, every fixed parameter, spinewalk's version): rerunning with anything
different is refused before anything is written.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .._version import __version__
from ..model.params import ParameterError, make_config
from ..studies.executors import MAX_TRIES, InProcess, Task, choose_executor, n_workers_hint
from ..studies.interrupts import raise_if_interrupt, sigint_held
from .objectives import Constraint, Objective, Plan, evaluate, make_constraints, make_objectives
from .space import Dimension, make_space, space_of_record
from .storage import STALE_AFTER_S, Heartbeat, describe, open_storage, release

log = logging.getLogger(__name__)

FINGERPRINT_ATTR = "spinewalk_search"
FORMAT = 1
SAMPLERS = ("tpe", "cmaes", "nsga2", "random", "grid")
DEFAULT_STUDY = "spinewalk"
POLL_S = 1.0  # while other processes' trials run, look again this often
BUDGET_S = 0.5  # how stale the driver's count of the study's trials may be (see optimize)
EXACT_BELOW = 16  # ... except near the end: with fewer trials left, it is read at every ask


@dataclass(frozen=True)
class Search:
    """What a study searches: the space, the objectives and constraints, the fixed parameters."""

    space: tuple[Dimension, ...]
    plan: Plan
    base: dict[str, Any]

    def record(self) -> dict[str, Any]:
        return {"format": FORMAT, "space": [d.record() for d in self.space],
                "objectives": [o.spec() for o in self.plan.objectives],
                "constraints": [c.spec() for c in self.plan.constraints],
                "base": dict(sorted(self.base.items()))}

    @property
    def directions(self) -> list[str]:
        return ["maximize" if o.direction == "max" else "minimize" for o in self.plan.objectives]

    @classmethod
    def of_record(cls, rec: Mapping[str, Any]) -> Search:
        return cls(space_of_record(rec["space"]),
                   Plan(make_objectives(rec["objectives"]), make_constraints(rec["constraints"])),
                   dict(rec["base"]))


def make_search(params, objectives: Sequence[str | Objective],
                constraints: Sequence[str | Constraint] = (),
                base: Mapping[str, Any] | None = None) -> Search:
    """The checked :class:`Search` (every name, range and choice checked; nothing opened)."""
    base = dict(base or {})
    plan = Plan(make_objectives(objectives), make_constraints(constraints))
    return Search(make_space(params, base), plan, base)


def differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    out = []
    for key in ("space", "objectives", "constraints", "base"):
        if old.get(key) != new.get(key):
            out.append(f"{key}: recorded {old.get(key)}, given {new.get(key)}")
    return out


# ---- samplers -----------------------------------------------------------------------------------


def make_sampler(name: str | None, search: Search, seed: int | None):
    """Optuna's sampler ``name`` (SAMPLERS; None: TPE for one objective, NSGA-II for several)."""
    import optuna

    multi = len(search.plan.objectives) > 1
    name = name or ("nsga2" if multi else "tpe")
    if name not in SAMPLERS:
        raise ParameterError(f"unknown sampler '{name}' (known: {', '.join(SAMPLERS)})")
    if name == "tpe":
        # constant_liar: trials in flight count as bad guesses, so parallel asks spread out.
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)
    if name == "cmaes":
        if multi:
            raise ParameterError("--sampler cmaes optimises one objective; use nsga2 or tpe")
        if any(d.kind == "choice" for d in search.space):
            raise ParameterError("--sampler cmaes searches numeric ranges only; use tpe for "
                                 "choices")
        return optuna.samplers.CmaEsSampler(seed=seed)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    return optuna.samplers.GridSampler({d.name: d.grid() for d in search.space}, seed=seed)


def grid_size(search: Search) -> int:
    return math.prod(len(d.grid()) for d in search.space)


# ---- the study ----------------------------------------------------------------------------------


def open_study(storage, study_name: str, search: Search | None, sampler_name: str | None,
               seed: int | None):
    """(study, search): the existing study (its record checked against ``search``) or a new one.

    Nothing is written to an existing study whose record differs (ParameterError naming the
    differences); ``search`` None resumes the recorded search.
    """
    import optuna

    try:
        study = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        study = None
    if study is not None:
        rec = _record(study)
        if rec is None:
            raise ParameterError(f"study '{study_name}' was not made by spinewalk optimize "
                                 f"(no '{FINGERPRINT_ATTR}' record); give another --study name")
        if search is None:
            search = Search.of_record(rec)
        elif differences(rec, search.record()):
            raise ParameterError(f"study '{study_name}' exists with another search ("
                                 + "; ".join(differences(rec, search.record()))
                                 + "); give the same one, or another --study name")
        # A resumed sampler is seeded past the trials so far, so that it does not repeat them.
        n = len(study.get_trials(deepcopy=False))
        sampler = make_sampler(sampler_name, search, None if seed is None else seed + n)
        return optuna.load_study(study_name=study_name, storage=storage, sampler=sampler), search
    if search is None:
        raise ParameterError(f"no study '{study_name}' in this storage: give --param and "
                             f"--objective to start one")
    sampler = make_sampler(sampler_name, search, seed)
    try:
        study = optuna.create_study(study_name=study_name, storage=storage, sampler=sampler,
                                    directions=search.directions)
    except optuna.exceptions.DuplicatedStudyError:  # another process made it just now
        time.sleep(POLL_S)
        return open_study(storage, study_name, search, sampler_name, seed)
    study.set_user_attr(FINGERPRINT_ATTR, search.record())
    study.set_user_attr("spinewalk_version", __version__)
    return study, search


def open_recorded(storage, study_name: str):
    """(study, search) of an existing spinewalk study (ParameterError if there is none)."""
    import optuna

    try:
        study = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        names = [s.study_name for s in optuna.get_all_study_summaries(storage)]
        raise ParameterError(f"no study '{study_name}' in this storage"
                             + (f" (it holds: {', '.join(names)})" if names else " (it is "
                                "empty)")) from None
    rec = _record(study)
    if rec is None:
        raise ParameterError(f"study '{study_name}' was not made by spinewalk optimize")
    return study, Search.of_record(rec)


def _record(study) -> dict[str, Any] | None:
    for _ in range(5):  # a study another process has just created gets its record a moment later
        rec = study.user_attrs.get(FINGERPRINT_ATTR)
        if rec is not None or study.get_trials(deepcopy=False):
            return rec
        time.sleep(POLL_S / 5)
    return study.user_attrs.get(FINGERPRINT_ATTR)


# ---- the result ---------------------------------------------------------------------------------


@dataclass
class SearchResult:
    """What :func:`optimize` did and found. ``best``: the best feasible trials (one for a single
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


def tell_study(study, trial, values: Sequence[float] | None = None, state=None) -> None:
    """``study.tell(trial, values, state=state)`` without reading the told trial back.

    ``Study.tell`` returns a copy of the finished trial, which it reads again from the storage:
    with SQL storages a query per table of the trial (six), about a tenth of a trial's Optuna
    work; the driver never uses it. Optuna's own ``Study.optimize`` tells through the same
    ``_tell_with_warning`` (its checks, the sampler's ``after_trial``, the state and values
    stored), which this calls; where an Optuna version lacks it, ``study.tell``.
    """
    tell = _private_tell()
    if tell is None:  # pragma: no cover - another Optuna layout
        study.tell(trial, values, state=state)
        return
    tell(study=study, trial=trial, value_or_values=values, state=state)


@functools.cache
def _private_tell():
    """Optuna's ``_tell_with_warning`` where it has the keywords :func:`tell_study` passes, else
    None (it is private: another version may move or change it)."""
    try:
        from optuna.study._tell import _tell_with_warning
    except ImportError:  # pragma: no cover
        return None
    names = inspect.signature(_tell_with_warning).parameters
    if not {"study", "trial", "value_or_values", "state"} <= set(names):
        return None  # pragma: no cover
    return _tell_with_warning


def run_trial(evaluator: Callable, base: dict, params: dict, plan: Plan) -> dict[str, Any]:
    """One trial in a worker: ``evaluator(base, params, plan)``, an exception as ``{"error"}``."""
    try:
        return evaluator(base, params, plan)
    except Exception as err:  # noqa: BLE001 - the trial is told failed, the study goes on
        raise_if_interrupt(err)
        return {"error": f"{type(err).__name__}: {err}"}


def optimize(params: Sequence[str] | Mapping[str, Any] | None = None,
             objectives: Sequence[str | Objective] = ("speed_mps:max",), *,
             constraints: Sequence[str | Constraint] = (), base: Mapping[str, Any] | None = None,
             n_trials: int = 100, sampler: str | None = None, seed: int | None = None,
             storage: str | None = None, study_name: str = DEFAULT_STUDY,
             workers: int | None = None, scheduler: str | None = None,
             dask_local: int | None = None, stale_after_s: int = STALE_AFTER_S,
             evaluator: Callable | None = None,
             on_trial: Callable[[int, int, dict], None] | None = None) -> SearchResult:
    """Search walker designs with Optuna (docs/optimize.md).

    ``params``: the search space, specs ``["alpha=90:175", "k=100:2000:log", "N=6:10:int",
    "cable=linear,tension_only"]`` or a mapping ``{name: spec or list of choices}`` (docs/model.md
    names); None resumes the study recorded in ``storage``. ``objectives``: summary fields or
    derived measures with ``:max`` / ``:min`` (several: a multi-objective study and its Pareto
    front); ``constraints``: ``walking``, ``no_lift_off``, ``stable``, ``NAME<=X``, ``NAME>=X``.
    ``base``: every fixed parameter. ``n_trials``: complete trials the study should hold (a
    rerun continues up to it). ``sampler``: "tpe" (default for one objective), "cmaes",
    "nsga2" (default for several), "random" or "grid"; ``seed`` makes a new study reproducible
    with ``workers=1``. ``storage``: None (memory), an SQLAlchemy URL (``sqlite:///study.db``)
    or ``journal:FILE``. Executors as in ``run_sweep``. ``stale_after_s``: a RUNNING trial
    without heartbeat this long is a dead process's, failed and retried. ``evaluator``: replaces
    :func:`.objectives.evaluate` (a module-level function, e.g. an analytic test objective).
    ``on_trial(done, total, result)`` is called after each told trial (progress).

    Raises ParameterError for bad input (before any storage is written) and KeyboardInterrupt on
    Ctrl-C (the trials in flight are failed and queued for retry).
    """
    import optuna
    from optuna.trial import TrialState

    if not isinstance(n_trials, int) or isinstance(n_trials, bool) or n_trials < 1:
        raise ParameterError(f"--trials needs a number >= 1, got {n_trials!r}")
    search = None if params is None else make_search(params, objectives, constraints, base)
    if sampler is not None and sampler not in SAMPLERS:
        raise ParameterError(f"unknown sampler '{sampler}' (known: {', '.join(SAMPLERS)})")
    if search is not None:
        make_sampler(sampler, search, seed)  # refuse cmaes on choices etc. before opening
    executor = choose_executor(workers, scheduler, dask_local)
    store = open_storage(storage, stale_after_s)
    study, search = open_study(store, study_name, search, sampler, seed)
    sampler_name = sampler or ("nsga2" if len(search.plan.objectives) > 1 else "tpe")
    if sampler_name == "grid":
        n_trials = min(n_trials, grid_size(search))  # the grid sampler repeats itself after
    heart = Heartbeat(store, stale_after_s)
    evaluator = evaluator or evaluate
    base_params = dict(search.base)
    in_flight: dict[int, Any] = {}
    clock = {"optuna": 0.0, "new": 0}
    t0 = time.perf_counter()

    def count(*states) -> int:
        return len(study.get_trials(deepcopy=False, states=states))

    # Trials still to ask for: the study's count, read again at most every BUDGET_S (reading
    # costs a query per ask otherwise), less those asked here since.
    budget = {"left": 0, "read": -math.inf}

    def left() -> int:
        if budget["left"] <= EXACT_BELOW or time.perf_counter() - budget["read"] > BUDGET_S:
            budget["left"] = n_trials - count(TrialState.COMPLETE, TrialState.RUNNING)
            budget["read"] = time.perf_counter()
        return budget["left"]

    def tasks():
        while True:
            t = time.perf_counter()
            if left() <= 0:
                clock["optuna"] += time.perf_counter() - t
                return
            budget["left"] -= 1
            with sigint_held():  # a Ctrl-C waits until the trial is known here (to fail it)
                trial = study.ask()
                in_flight[trial.number] = trial
                heart.beat(trial._trial_id)
                values = {d.name: d.suggest(trial) for d in search.space}
            clock["optuna"] += time.perf_counter() - t
            yield Task(trial.number, (evaluator, base_params, values, search.plan))

    def tell(task: Task, result: dict[str, Any]) -> None:
        t = time.perf_counter()
        with sigint_held():  # told and forgotten here together, or neither
            _tell(task, result)
        clock["optuna"] += time.perf_counter() - t
        if on_trial is not None:
            on_trial(done_before + clock["new"], n_trials, result)

    def _tell(task: Task, result: dict[str, Any]) -> None:
        trial = in_flight[task.key]
        try:
            if "error" in result:
                log.warning("trial %d failed: %s", trial.number, result["error"])
                trial.set_user_attr("spinewalk", {"error": result["error"]})
                tell_study(study, trial, state=TrialState.FAIL)
            else:
                trial.set_user_attr("spinewalk", result)
                tell_study(study, trial, result["values"])
                clock["new"] += 1
        except RuntimeError as err:
            # The grid sampler calls study.stop() once the grid is done, which Optuna refuses
            # outside study.optimize - after storing the trial (tell's `finally`).
            if "Study.stop" not in str(err):
                raise
        except optuna.exceptions.UpdateFinishedTrialError:
            log.warning("trial %d was failed as stale by another process (no heartbeat for "
                        "%d s); its retry runs again", trial.number, stale_after_s)
        del in_flight[task.key]
        heart.done(trial._trial_id)

    done_before = count(TrialState.COMPLETE)  # (for progress: others' trials are not counted)
    with heart.running(), executor:
        try:
            heart.fail_stale(study)
            failed_at_start = count(TrialState.FAIL)
            while count(TrialState.COMPLETE) < n_trials:
                asked_before = clock["new"]
                given_up = (in_rounds(executor, tasks, tell, n_workers_hint(workers, dask_local))
                            if seed is not None and not isinstance(executor, InProcess) else
                            executor.map_blocks(run_trial, tasks(), tell))
                for key in given_up:
                    # Its worker died MAX_TRIES times: the design is given up, not retried.
                    trial = in_flight.pop(key)
                    heart.done(trial._trial_id)
                    trial.set_user_attr("spinewalk", {"error": "its worker process died "
                                                               f"{MAX_TRIES} times"})
                    study.tell(trial, state=TrialState.FAIL)
                if count(TrialState.FAIL) - failed_at_start >= n_trials:
                    break  # a study whose every trial raises must still end
                if clock["new"] == asked_before and count(TrialState.COMPLETE) < n_trials:
                    # Other processes' trials (or dead ones not stale yet) hold the rest.
                    time.sleep(POLL_S)
                    heart.fail_stale(study)
        except BaseException:
            heart.fail_now(study, list(in_flight.values()))
            raise
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    release(store)
    feasible = sum(bool(t.user_attrs.get("spinewalk", {}).get("feasible")) for t in complete)
    return SearchResult(study_name, describe(storage), search, sampler_name,
                        best_trials(study, search), len(complete), feasible,
                        count(TrialState.FAIL), clock["new"], executor.name,
                        time.perf_counter() - t0, clock["optuna"], study)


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


def resimulate(search: Search, params: Mapping[str, Any], evaluator: Callable | None = None
               ) -> dict[str, Any]:
    """A design evaluated again from scratch in this process (for reports: its values must equal
    the stored ones)."""
    make_config(**search.base, **params)
    return (evaluator or evaluate)(dict(search.base), dict(params), search.plan)


__all__ = ["DEFAULT_STUDY", "FINGERPRINT_ATTR", "SAMPLERS", "Search", "SearchResult",
           "best_trials", "differences", "grid_size", "in_rounds", "make_sampler", "make_search",
           "open_recorded", "open_study", "optimize", "resimulate", "run_trial"]

"""``optimize()``: an Optuna study of walker designs, its trials run through the executor layer.

``optimize`` checks its input, opens the storage and the study (a new one, or the one the storage
holds, its record checked), and hands them to :class:`.driver.Driver`, which asks, evaluates and
tells the trials. The study is the storage's: the number of trials asked for is the study's
total, so rerunning the same call continues it until it holds ``n_trials`` complete trials, and
several processes on one study share its work.

A study records what it searches in its user attribute ``spinewalk_search`` (the space, the
objectives and constraints, every fixed parameter, spinewalk's version): rerunning with anything
different is refused before anything is written.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .._version import __version__
from ..model.params import ParameterError, make_config
from ..studies.executors import InProcess, choose_executor, n_workers_hint
from .driver import POLL_S, Driver, SearchResult, best_trials, in_rounds, run_trial
from .objectives import (
    Constraint,
    Objective,
    Plan,
    check_plan,
    evaluate,
    make_constraints,
    make_objectives,
)
from .space import Dimension, make_space, space_of_record
from .storage import STALE_AFTER_S, open_storage

FINGERPRINT_ATTR = "spinewalk_search"
FORMAT = 1
SAMPLERS = ("tpe", "cmaes", "nsga2", "random", "grid")
DEFAULT_STUDY = "spinewalk"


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
    space = make_space(params, base)
    check_plan(plan, base, [d.name for d in space])
    return Search(space, plan, base)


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
    name = name or default_sampler(search)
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


def default_sampler(search: Search) -> str:
    """TPE for one objective, NSGA-II for several."""
    return "nsga2" if len(search.plan.objectives) > 1 else "tpe"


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
    search = _checked_search(params, objectives, constraints, base, n_trials, sampler, seed)
    executor = choose_executor(workers, scheduler, dask_local)
    store = open_storage(storage, stale_after_s)
    study, search = open_study(store, study_name, search, sampler, seed)
    sampler_name = sampler or default_sampler(search)
    if sampler_name == "grid":
        n_trials = min(n_trials, grid_size(search))  # the grid sampler repeats itself after
    # A seeded study on several workers is told in rounds, in the order asked (in_rounds).
    rounds = (n_workers_hint(workers, dask_local)
              if seed is not None and not isinstance(executor, InProcess) else None)
    driver = Driver(study, store, search, n_trials, sampler_name=sampler_name,
                    storage_url=storage, executor=executor, round_size=rounds,
                    evaluator=evaluator or evaluate, stale_after_s=stale_after_s,
                    on_trial=on_trial)
    return driver.run()


def _checked_search(params, objectives, constraints, base, n_trials, sampler,
                    seed) -> Search | None:
    """The checked :class:`Search` (None: resume the recorded one), every argument checked
    before anything is opened (ParameterError naming the field)."""
    if not isinstance(n_trials, int) or isinstance(n_trials, bool) or n_trials < 1:
        raise ParameterError(f"--trials needs a number >= 1, got {n_trials!r}")
    search = None if params is None else make_search(params, objectives, constraints, base)
    if sampler is not None and sampler not in SAMPLERS:
        raise ParameterError(f"unknown sampler '{sampler}' (known: {', '.join(SAMPLERS)})")
    if search is not None:
        make_sampler(sampler, search, seed)  # refuse cmaes on choices etc. before opening
    return search


def resimulate(search: Search, params: Mapping[str, Any], evaluator: Callable | None = None
               ) -> dict[str, Any]:
    """A design evaluated again from scratch in this process (for reports: its values must equal
    the stored ones)."""
    make_config(**search.base, **params)
    return (evaluator or evaluate)(dict(search.base), dict(params), search.plan)


__all__ = ["DEFAULT_STUDY", "FINGERPRINT_ATTR", "SAMPLERS", "Driver", "Search", "SearchResult",
           "best_trials", "default_sampler", "differences", "grid_size", "in_rounds", "make_sampler",
           "make_search", "open_recorded", "open_study", "optimize", "resimulate", "run_trial"]

"""How long a walker survives rough ground: the mean first-passage time (MFPT) in front steps
(docs/model.md, "Stochastic stability").

:func:`mfpt` estimates it by Monte Carlo: ``runs`` walks from the paper's start on independent
terrains (``terrain_seed = seed + i``), each ending at its first failure (any outcome but walking)
or after ``max_steps`` forward steps of the front wheel (``t_end`` never stops them). The runs
are a sweep over ``terrain_seed`` (:func:`spinewalk.studies.sweep.run_sweep`): parallel over local
processes or a Dask cluster, resumable in a store, with a progress bar. A run that fails at its
n-th front step contributes n steps, a censored one ``max_steps``; the estimate is
:func:`spinewalk.analysis.mfpt_stats.mfpt_estimate` (S / F with its exact Poisson interval).
The runs integrate at :data:`MC_TOLERANCE` unless the configuration sets its own (:func:`tolerances`).

``method="mesh"`` computes it on the step terrain by the mesh method (:mod:`.mesh`).

:func:`mfpt_grid` does the Monte Carlo for every design of a grid at once (one sweep over the
designs and the seeds), for MFPT maps and curves: a Dataset over the grid's axes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.codes import INVALID, OUTCOMES, WALKING
from ..model.params import T_END_MAX_CAPPED, Config, ParameterError, as_config
from .mfpt_stats import MfptEstimate, mfpt_estimate

METHODS = ("mc", "mesh")
#: Default number of Monte Carlo runs and their cap in front steps.
RUNS = 100
MAX_STEPS = 1000
HISTOGRAM_BINS = 20
#: The integrator's tolerance (rtol = atol) of the Monte Carlo runs and the mesh's steps, unless
#: the configuration sets rtol or atol itself. A failure is a property of the terrain, not of the
#: last digits: against the default 1e-10, a run's outcome and step count agree on all but the
#: odd run that stalls at the edge of standing still (where any perturbation decides), collapse
#: and fall times to ~0.1 ms, the MFPT to a small part of its interval (docs/model.md,
#: "Stochastic stability"; tests/test_terrain.py), at about half the cost of a step.
MC_TOLERANCE = 1e-6


@dataclass(frozen=True)
class MfptResult:
    """The MFPT of one walker on rough ground, in front steps."""

    method: str  # "mc" or "mesh"
    estimate: MfptEstimate | None  # Monte Carlo: the censored estimate
    runs: int = 0
    max_steps: int = 0
    modes: dict[str, int] = field(default_factory=dict)  # failure outcome -> runs
    causes: dict[str, int] = field(default_factory=dict)  # failure cause -> runs
    steps_to_failure: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=int))
    kernel_s: float = 0.0  # seconds spent simulating (start-up excluded)
    mesh: dict[str, Any] | None = None  # the mesh method's numbers (:mod:`.mesh`)
    tolerances: dict[str, float] = field(default_factory=dict)  # the runs' rtol and atol

    @property
    def mfpt_steps(self) -> float | None:
        if self.mesh is not None:
            return self.mesh["mfpt_steps"]
        return self.estimate.mfpt_steps

    def histogram(self, bins: int = HISTOGRAM_BINS) -> dict[str, list]:
        """Counts of the failed runs' steps to failure in ``bins`` equal bins over [0, max_steps]."""
        counts, edges = np.histogram(self.steps_to_failure, bins=bins,
                                     range=(0, max(self.max_steps, 1)))
        return {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}

    def to_dict(self) -> dict[str, Any]:
        """One JSON-ready object (docs/reference/cli.md, ``spinewalk mfpt --json``)."""
        if self.mesh is not None:
            return {"method": self.method, **self.mesh, "kernel_s": self.kernel_s,
                    **self.tolerances}
        e = self.estimate
        return {"method": self.method, "mfpt_steps": e.mfpt_steps, "mfpt_lower": e.mfpt_lower,
                "ci95": list(e.ci95), "runs": self.runs, "max_steps": self.max_steps,
                "steps": e.steps, "failures": e.failures, "modes": dict(self.modes),
                "causes": dict(self.causes), "histogram": self.histogram(),
                "kernel_s": self.kernel_s, **self.tolerances}


def tolerances(config: Config) -> dict[str, float]:
    """The integrator's ``rtol`` and ``atol`` of ``config``'s Monte Carlo runs and mesh steps:
    its own where it sets either (``--set rtol=1e-10``), else :data:`MC_TOLERANCE` for both."""
    run = config.run
    if {"rtol", "atol"} & run.model_fields_set:
        return {"rtol": run.rtol, "atol": run.atol}
    return {"rtol": MC_TOLERANCE, "atol": MC_TOLERANCE}


def run_params(config: Config, max_steps: int) -> dict[str, Any]:
    """The parameters of each Monte Carlo run: ``config``'s, no time series, at most
    ``max_steps`` front steps, a t_end that never binds (every step must come within
    stall_time, or the run has stalled), and the tolerances of :func:`tolerances`."""
    if not isinstance(max_steps, int) or max_steps < 1:
        raise ParameterError(f"max_steps must be a number of front steps >= 1; got {max_steps!r}")
    t_end = (max_steps + 2) * config.run.stall_time + 1.0
    if t_end > T_END_MAX_CAPPED:
        raise ParameterError(f"max_steps = {max_steps} with stall_time = "
                             f"{config.run.stall_time:g} s would need t_end = {t_end:.4g} s, "
                             f"above its limit {T_END_MAX_CAPPED:g} s: lower max_steps or stall_time")
    flat = config.flat()
    flat.update(max_steps_front=max_steps, t_end=t_end, output_rate=0.0, **tolerances(config))
    flat.pop("terrain_seed")
    return flat


def mfpt(config: Config | Mapping[str, Any] | None = None, *, runs: int = RUNS,
         max_steps: int = MAX_STEPS, seed: int = 0, method: str = "mc",
         workers: int | None = None, scheduler: str | None = None, dask_local: int | None = None,
         store: str | Path | None = None, progress: bool = False,
         mesh_options: Mapping[str, Any] | None = None, **params: Any) -> MfptResult:
    """The mean first-passage time of ``config``'s walker (a Config, a dict of docs/model.md
    parameters or None, with ``params`` on top) on its rough ground, in front steps.

    ``method="mc"``: ``runs`` Monte Carlo walks on terrains ``terrain_seed = seed .. seed +
    runs - 1``, each capped at ``max_steps`` front steps (module docstring), on ``workers`` local
    processes (default: all cores) or a Dask cluster, resumable in ``store``. ``method="mesh"``:
    the mesh method on the step terrain (``terrain = steps``; :func:`.mesh.mesh_mfpt`, options
    ``mesh_options``).

    Raises ParameterError for bad input, KeyboardInterrupt on Ctrl-C (a store keeps every
    finished run).
    """
    if method not in METHODS:
        raise ParameterError(f"unknown method '{method}' (known: {', '.join(METHODS)})")
    config = as_config(config, params)
    if method == "mesh":
        from .mesh import mesh_mfpt

        return mesh_mfpt(config, seed=seed, workers=workers, progress=progress,
                         **dict(mesh_options or {}))
    _check_runs(runs, seed)
    from ..studies.sweep import run_sweep

    base = run_params(config, max_steps)
    ds = run_sweep({"terrain_seed": list(range(seed, seed + runs))}, base, store=store,
                   workers=workers, scheduler=scheduler, dask_local=dask_local,
                   progress=progress)
    return replace(monte_carlo_result(ds, max_steps), tolerances=tolerances(config))


#: Parameters a grid of designs cannot sweep (each design's runs set them).
_NOT_ON_GRID = ("terrain_seed", "max_steps_front", "t_end", "output_rate")


def mfpt_grid(grid: Mapping[str, Any], config: Config | Mapping[str, Any] | None = None, *,
              runs: int = RUNS, max_steps: int = MAX_STEPS, seed: int = 0,
              workers: int | None = None, scheduler: str | None = None,
              dask_local: int | None = None, store: str | Path | None = None,
              progress: bool = False, **params: Any):
    """The Monte Carlo MFPT of every design of ``grid`` (parameter -> values, as sweeps take
    them), each from the same ``runs`` terrains (``terrain_seed = seed + i``) capped at
    ``max_steps`` front steps: one sweep over the grid and terrain_seed (parallel, resumable in
    ``store``), reduced over the seeds.

    Returns an xarray Dataset over the grid's axes: ``mfpt_steps`` (NaN where no run failed),
    ``mfpt_lower`` (S / 3.689 there, else NaN), ``ci_low``, ``ci_high`` (NaN without a failure),
    ``steps``, ``failures``, and ``kernel_s``, ``rtol`` and ``atol`` in its attributes.
    """
    import xarray as xr

    from ..studies.sweep import run_sweep

    if not isinstance(grid, Mapping) or not grid:
        raise ParameterError("mfpt_grid needs a grid: parameter -> values")
    clash = [name for name in grid if name in _NOT_ON_GRID]
    if clash:
        raise ParameterError(f"the MFPT's runs set {', '.join(clash)} themselves: it cannot be a "
                             f"grid axis (--seed and --max-steps choose the runs)")
    config = as_config(config, params)
    _check_runs(runs, seed)
    base = run_params(config, max_steps)
    axes = {**dict(grid), "terrain_seed": list(range(seed, seed + runs))}
    ds = run_sweep(axes, base, store=store, workers=workers, scheduler=scheduler,
                   dask_local=dask_local, progress=progress)
    outcome = ds["outcome"].load()
    _check_done(np.asarray(outcome.values, dtype=int))
    failed = (outcome != WALKING).sum("terrain_seed")
    steps = ds["n_steps_front"].load().sum("terrain_seed")
    dims = failed.dims
    out = {k: np.full(failed.shape, np.nan) for k in ("mfpt_steps", "mfpt_lower", "ci_low",
                                                       "ci_high")}
    for idx in np.ndindex(failed.shape):
        e = mfpt_estimate(int(steps.values[idx]), int(failed.values[idx]))
        out["mfpt_steps"][idx] = np.nan if e.mfpt_steps is None else e.mfpt_steps
        out["mfpt_lower"][idx] = np.nan if e.mfpt_lower is None else e.mfpt_lower
        out["ci_low"][idx] = e.ci95[0]
        out["ci_high"][idx] = np.nan if e.ci95[1] is None else e.ci95[1]
    coords = {d: ds.coords[d].values for d in dims}
    result = xr.Dataset({**{k: (dims, v) for k, v in out.items()},
                         "steps": (dims, steps.values.astype(np.int64)),
                         "failures": (dims, failed.values.astype(np.int64))}, coords=coords)
    result.attrs.update(runs=runs, max_steps=max_steps, seed=seed,
                        kernel_s=float(ds.attrs.get("kernel_s", math.nan)), **tolerances(config))
    return result


def grid_points(ds) -> list[dict[str, Any]]:
    """The designs of an :func:`mfpt_grid` Dataset as JSON-ready rows: each axis' value, the
    estimate, its lower bound and interval (None where undefined), the steps and failures."""
    axes = list(ds["mfpt_steps"].dims)
    rows = []
    for idx in np.ndindex(ds["mfpt_steps"].shape):
        row = {a: ds[a].values[i].item() for a, i in zip(axes, idx)}
        for key in ("mfpt_steps", "mfpt_lower", "ci_low", "ci_high"):
            v = float(ds[key].values[idx])
            row[key] = None if math.isnan(v) else v
        row["steps"] = int(ds["steps"].values[idx])
        row["failures"] = int(ds["failures"].values[idx])
        rows.append(row)
    return rows


def _check_runs(runs: Any, seed: Any) -> None:
    if not isinstance(runs, int) or runs < 1:
        raise ParameterError(f"runs must be a number of runs >= 1; got {runs!r}")
    if not isinstance(seed, int) or seed < 0 or seed + runs - 1 > 2 ** 63 - 1:
        raise ParameterError(f"seed must be an integer >= 0 (terrain_seed = seed + i); got {seed!r}")


def _check_done(outcome: np.ndarray) -> None:
    if np.any(outcome < 0):
        raise ParameterError(f"{int(np.sum(outcome < 0))} of the {outcome.size} runs are not "
                             f"done; resume the store first")
    broken = outcome >= INVALID  # a sweep's "invalid" or "error" point
    if np.any(broken):
        raise ParameterError(f"{int(broken.sum())} of the {outcome.size} runs could not be run "
                             f"(invalid parameters or an exception): no MFPT from them")


def monte_carlo_result(ds, max_steps: int) -> MfptResult:
    """The MFPT of a finished sweep over terrain_seed (:func:`mfpt`)."""
    from ..model.codes import cause_message

    outcome = np.asarray(ds["outcome"].values, dtype=int)
    _check_done(outcome)
    steps = np.asarray(ds["n_steps_front"].values, dtype=int)
    cause = np.asarray(ds["cause"].values, dtype=int)
    failed = outcome != WALKING
    modes: dict[str, int] = {}
    causes: dict[str, int] = {}
    for o, c in zip(outcome[failed], cause[failed]):
        modes[OUTCOMES[o]] = modes.get(OUTCOMES[o], 0) + 1
        causes[cause_message(c)] = causes.get(cause_message(c), 0) + 1
    estimate = mfpt_estimate(int(steps.sum()), int(failed.sum()))
    kernel_s = float(ds.attrs.get("kernel_s", math.nan))
    return MfptResult("mc", estimate, int(outcome.size), int(max_steps), modes, causes,
                      steps[failed].copy(), kernel_s)

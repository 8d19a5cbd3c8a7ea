"""How long a walker survives rough ground: the mean first-passage time (MFPT) in front steps
(docs/model.md, "Stochastic stability").

:func:`mfpt` estimates it by Monte Carlo: ``runs`` walks from the paper's start on independent
terrains (``terrain_seed = seed + i``), each ending at its first failure (any outcome but walking)
or after ``max_steps`` forward steps of the front wheel (``t_end`` never stops them). The runs
are a sweep over ``terrain_seed`` (:func:`spinewalk.studies.sweep.run_sweep`): parallel over local
processes or a Dask cluster, resumable in a store, with a progress bar. A run that fails at its
n-th front step contributes n steps, a censored one ``max_steps``; the estimate is
:func:`spinewalk.analysis.mfpt_stats.mfpt_estimate` (S / F with its exact Poisson interval).
The runs integrate at :data:`.mfpt_stats.MC_TOLERANCE` unless the configuration sets its own
(:func:`.mfpt_stats.tolerances`); :class:`.mfpt_stats.MfptResult` holds either method's result.
S / F assumes memoryless failures; :func:`.mfpt_stats.hazard_change` checks that on the runs, and
where it fails :func:`mfpt` warns (``MemoryWarning``), as ``spinewalk mfpt`` does on stderr.

``method="mesh"`` computes it on the step terrain by the mesh method (:mod:`.mesh`).

:func:`mfpt_grid` does the Monte Carlo for every design of a grid at once (one sweep over the
designs and the seeds), for MFPT maps and curves: a Dataset over the grid's axes.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..model.codes import INVALID, OUTCOMES, WALKING
from ..model.params import T_END_MAX_CAPPED, Config, ParameterError, as_config
from .mfpt_stats import (  # noqa: F401  (MC_TOLERANCE: re-exported, the runs' tolerance)
    MC_TOLERANCE,
    MemoryWarning,
    MfptResult,
    hazard_change,
    memory_warnings,
    mfpt_estimate,
    tolerances,
)

METHODS = ("mc", "mesh")
#: Default number of Monte Carlo runs and their cap in front steps.
RUNS = 100
MAX_STEPS = 1000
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


def _refuse_owned(config: Config | Mapping[str, Any] | None, params: Mapping[str, Any]) -> None:
    """ParameterError for a terrain_seed or max_steps_front among the given parameters: each
    run sets them itself (terrain_seed = seed + i, max_steps_front = max_steps)."""
    given = set(params) | (set(config) if isinstance(config, Mapping) else set())
    owned = sorted(given & {"terrain_seed", "max_steps_front"})
    if owned:
        raise ParameterError(f"mfpt sets {', '.join(owned)} for each run (terrain_seed = seed "
                             f"+ i, max_steps_front = max_steps): give seed and max_steps")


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
    _refuse_owned(config, params)
    config = as_config(config, params)
    if method == "mesh":
        from .mesh import mesh_mfpt

        monte_carlo = [name for name, value in (("store", store), ("scheduler", scheduler),
                                                ("dask_local", dask_local)) if value is not None]
        if monte_carlo:
            raise ParameterError(f"{', '.join(monte_carlo)}: Monte Carlo's (method='mc'); the "
                                 f"mesh method keeps no store and runs on local processes")

        return mesh_mfpt(config, seed=seed, workers=workers, progress=progress,
                         **dict(mesh_options or {}))
    _check_runs(runs, seed)
    from ..studies.sweep import run_sweep

    base = run_params(config, max_steps)
    ds = run_sweep({"terrain_seed": list(range(seed, seed + runs))}, base, store=store,
                   workers=workers, scheduler=scheduler, dask_local=dask_local,
                   progress=progress)
    result = replace(monte_carlo_result(ds, max_steps), tolerances=tolerances(config))
    for line in memory_warnings(result.to_dict()):
        warnings.warn(line.removeprefix("warning: "), MemoryWarning, stacklevel=2)
    return result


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
    ``steps``, ``failures``, the check of memoryless failures (:func:`.mfpt_stats.hazard_change`:
    ``hazard_ratio``, ``hazard_ci_low``, ``hazard_ci_high``, NaN where it tells nothing or the
    end is unbounded), and ``kernel_s``, ``rtol`` and ``atol`` in its attributes.
    """
    import xarray as xr

    from ..studies.sweep import run_sweep

    if not isinstance(grid, Mapping) or not grid:
        raise ParameterError("mfpt_grid needs a grid: parameter -> values")
    clash = [name for name in grid if name in _NOT_ON_GRID]
    if clash:
        raise ParameterError(f"the MFPT's runs set {', '.join(clash)} themselves: it cannot be a "
                             f"grid axis (--seed and --max-steps choose the runs)")
    _refuse_owned(config, params)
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
                                                       "ci_high", "hazard_ratio",
                                                       "hazard_ci_low", "hazard_ci_high")}
    run_steps = ds["n_steps_front"].transpose(*dims, "terrain_seed").values
    run_failed = (outcome != WALKING).transpose(*dims, "terrain_seed").values
    for idx in np.ndindex(failed.shape):
        memory = hazard_change(run_steps[idx], run_failed[idx])
        if memory["memoryless"] is not None:
            ci = memory["hazard_ratio_ci95"]
            for key, v in (("hazard_ratio", memory["hazard_ratio"]), ("hazard_ci_low", ci[0]),
                           ("hazard_ci_high", ci[1])):
                out[key][idx] = np.nan if v is None else v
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
    estimate, its lower bound and interval, the check of memoryless failures (None where
    undefined), the steps and failures."""
    axes = list(ds["mfpt_steps"].dims)
    keys = ["mfpt_steps", "mfpt_lower", "ci_low", "ci_high"]
    keys += [k for k in ("hazard_ratio", "hazard_ci_low", "hazard_ci_high") if k in ds]
    rows = []
    for idx in np.ndindex(ds["mfpt_steps"].shape):
        row = {a: ds[a].values[i].item() for a, i in zip(axes, idx)}
        for key in keys:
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
                      steps[failed].copy(), kernel_s, memory=hazard_change(steps, failed))

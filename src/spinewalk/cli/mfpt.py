"""``spinewalk mfpt``: the mean first-passage time on rough ground (spinewalk.analysis.mfpt)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from ..model.params import ParameterError, make_config
from .common import (
    ConfigOpt,
    JsonOpt,
    PresetOpt,
    SetOpt,
    check_out_dir,
    check_output,
    check_output_dir,
    check_workers,
    err_console,
    fail,
    gather_params,
    interruptible,
    note_compiling,
    one_line,
    out_dir_interrupted,
    print_json,
    say,
)
from .plotting import check_figure_path
from .studies import DaskLocalOpt, NoProgressOpt, SchedulerOpt, WorkersOpt

RunsOpt = Annotated[int, typer.Option("--runs", min=1, help="Monte Carlo runs, each on its own "
                                      "terrain (terrain_seed = --seed + i)")]
MaxStepsOpt = Annotated[int, typer.Option("--max-steps", min=1, help="a run ends at its first "
                                          "failure or after this many front steps")]
SeedOpt = Annotated[int, typer.Option("--seed", min=0, help="terrain_seed of the first run")]
MethodOpt = Annotated[str, typer.Option("--method", help="mc (Monte Carlo) or mesh (the mesh "
                                        "method on the step terrain, terrain = steps)")]
StoreOpt = Annotated[Path | None, typer.Option(
    "--store", help="Zarr store of the runs, written as chunks finish; an existing one is "
                    "resumed; default: none, kept in memory only")]
PlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="write a figure to PNG, PDF or SVG: the histogram of the steps to failure; "
                   "with --grid, the MFPT against its one axis or the map over its two")]
GridOpt = Annotated[list[str] | None, typer.Option(
    "--grid", help="NAME=start:stop:step or NAME=v1,v2,...: the MFPT of every design of the grid "
                   "(Monte Carlo, the same terrains for each); repeatable, one axis each")]
LevelsOpt = Annotated[int, typer.Option("--levels", min=5, help="mesh: levels of each quantized "
                                        "draw of the step terrain")]
SamplesOpt = Annotated[int, typer.Option("--samples", min=400, help="mesh: sampled front "
                                          "touchdowns that make its points (the convergence "
                                          "check uses a quarter of them)")]


def _interrupted(store: Path | None) -> str:
    if store is None or not store.exists():
        return "interrupted: nothing was saved (give --store PATH.zarr to keep finished runs)"
    from ..studies.sweep import open_sweep

    done = open_sweep(store)["done"].values
    return (f"interrupted after {int(done.sum())} of {done.size} runs; finished runs are kept in "
            f"{store}; rerun the same command to resume")


def mfpt(
    ctx: typer.Context,
    runs: RunsOpt = 100,
    max_steps: MaxStepsOpt = 1000,
    seed: SeedOpt = 0,
    workers: WorkersOpt = None,
    method: MethodOpt = "mc",
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    store: StoreOpt = None,
    scheduler: SchedulerOpt = None,
    dask_local: DaskLocalOpt = None,
    plot: PlotOpt = None,
    grid: GridOpt = None,
    levels: LevelsOpt = 7,
    samples: SamplesOpt = 2_000,
    no_progress: NoProgressOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Mean first-passage time on rough ground: Monte Carlo runs on independent terrains (the
    censored maximum-likelihood estimate, its exact Poisson 95% interval, the failure modes and a
    check that the failures are memoryless, which the estimate assumes), or
    the mesh method on the step terrain; docs/model.md, Stochastic stability. With --grid, the
    Monte Carlo MFPT of every design of a grid. The runs integrate at rtol = atol = 1e-6, which
    leaves the statistics unchanged (docs/model.md); --set rtol=... sets another."""
    from ..analysis.mesh import MeshWarning, mesh_warnings
    from ..analysis.mfpt import METHODS
    from ..analysis.mfpt import mfpt as run_mfpt
    from ..analysis.mfpt_stats import MemoryWarning, memory_warnings

    with interruptible(lambda: _interrupted(store)):
        try:
            if method not in METHODS:
                raise ParameterError(f"--method must be one of {', '.join(METHODS)}; got "
                                     f"'{method}'")
            _check_method_options(ctx, method, {"--store": store, "--plot": plot,
                                                "--scheduler": scheduler,
                                                "--dask-local": dask_local})
            check_workers("--workers", workers)
            if plot is not None:
                check_figure_path(plot)
                check_output(plot, "--plot")
            if store is not None and not store.exists():
                check_output_dir(store, "--store")
            params = gather_params(config, set_, preset)
            _refuse_run_settings(params, {
                "terrain_seed": "run i walks on terrain_seed = --seed + i",
                "max_steps_front": "give --max-steps"})
            make_config(**params)  # every value checked before any work
            axes = _grid_axes(grid, method, plot)
            note_compiling()
            progress = not no_progress and not as_json
            if axes:
                from ..analysis.mfpt import mfpt_grid

                ds = mfpt_grid(axes, params, runs=runs, max_steps=max_steps, seed=seed,
                               workers=workers, scheduler=scheduler, dask_local=dask_local,
                               store=store, progress=progress)
            else:
                with warnings.catch_warnings():  # printed below, as lines of their own
                    warnings.simplefilter("ignore", MeshWarning)
                    warnings.simplefilter("ignore", MemoryWarning)
                    result = run_mfpt(params, runs=runs, max_steps=max_steps, seed=seed,
                                      method=method, workers=workers, scheduler=scheduler,
                                      dask_local=dask_local, store=store, progress=progress,
                                      mesh_options={"levels": levels, "samples": samples})
        except ParameterError as err:
            fail(str(err))
        except OSError as err:  # a full disk under the store
            err_console.print(f"[bold red]error:[/] {escape(one_line(str(err)))}", soft_wrap=True)
            raise typer.Exit(code=1) from None
    if axes:
        _grid_output(ds, plot, params, as_json)
        return
    if plot is not None and result.estimate is not None:
        from ..plots.mfpt import mfpt_figure

        mfpt_figure(result, plot, title=_title(params))
    out = result.to_dict()
    for line in mesh_warnings(out) + memory_warnings(out):
        say(line)
    if as_json:
        print_json(out)
        return
    _print(out, plot)


def _refuse_run_settings(params: dict[str, Any], owned: dict[str, str]) -> None:
    """Refuse parameters the command sets for each run itself (``owned``: name -> what sets
    it), which a --set, --config or --preset would otherwise change without effect."""
    given = [f"{name} ({why})" for name, why in owned.items() if name in params]
    if given:
        raise ParameterError(f"the command sets {', '.join(given)}; remove "
                             f"{'it' if len(given) == 1 else 'them'} from --set, --config and "
                             f"--preset")


def _check_method_options(ctx: typer.Context, method: str, given: dict[str, Any]) -> None:
    """Refuse the options of the other method, which would be ignored: the mesh method has no
    runs, cap, store, cluster or histogram (``given``: those options' values, None when not
    given); Monte Carlo has no mesh."""
    def typed(name: str) -> bool:  # by name: typer carries its own copy of click's enum
        source = ctx.get_parameter_source(name)
        return source is not None and source.name == "COMMANDLINE"

    if method == "mesh":
        other = [flag for flag, value in given.items() if value is not None]
        other += [flag for name, flag in (("runs", "--runs"), ("max_steps", "--max-steps"))
                  if typed(name)]
        if other:
            raise ParameterError(f"{', '.join(other)}: Monte Carlo's (--method mc); the mesh "
                                 f"method takes --samples, --levels, --seed (its sampling's) and "
                                 f"--workers, and keeps no store or histogram")
    else:
        other = [flag for name, flag in (("levels", "--levels"), ("samples", "--samples"))
                 if typed(name)]
        if other:
            raise ParameterError(f"{', '.join(other)}: the mesh method's (--method mesh)")


def _grid_axes(grid: list[str] | None, method: str, plot: Path | None) -> dict[str, list]:
    """The --grid axes, checked (Monte Carlo only; a --plot needs one or two of them)."""
    from ..studies.grid import parse_grid_spec

    axes: dict[str, list] = {}
    for text in grid or []:
        name, values = parse_grid_spec(text)
        if name in axes:
            raise ParameterError(f"--grid '{name}' is given twice")
        axes[name] = values
    if axes and method != "mc":
        raise ParameterError("--grid runs the Monte Carlo method (--method mc) for each design")
    if axes and plot is not None and len(axes) > 2:
        raise ParameterError("--plot draws the MFPT over one or two --grid axes")
    return axes


def _grid_output(ds, plot: Path | None, params: dict[str, Any], as_json: bool) -> None:
    """The grid's MFPTs: a figure (--plot), then JSON or a table."""
    from ..analysis.mfpt import grid_points

    axes = list(ds["mfpt_steps"].dims)
    if plot is not None:
        from ..plots.mfpt import mfpt_curves, mfpt_map

        if len(axes) == 1:
            mfpt_curves({_title(params): ds}, axes[0], plot)
        else:
            mfpt_map(ds, plot, title=_title(params))
    points = grid_points(ds)
    out = {"method": "mc", "grid": {a: [v.item() for v in ds[a].values] for a in axes},
           "runs": int(ds.attrs["runs"]), "max_steps": int(ds.attrs["max_steps"]),
           "seed": int(ds.attrs["seed"]), "kernel_s": float(ds.attrs["kernel_s"]),
           "rtol": float(ds.attrs["rtol"]), "atol": float(ds.attrs["atol"]), "points": points}
    if as_json:
        print_json(out)
        return
    from rich.console import Console

    table = Table(title=f"mean first-passage time over the grid ({out['runs']} runs of at most "
                        f"{out['max_steps']} steps each)")
    for a in axes:
        table.add_column(a)
    for col in ("MFPT [steps]", "95 % interval", "failures"):
        table.add_column(col)
    for p in points:
        if p["mfpt_steps"] is None:
            value, ci = f"> {p['mfpt_lower']:.4g}", "no failure"
        else:
            value, ci = f"{p['mfpt_steps']:.4g}", f"{p['ci_low']:.4g} .. {p['ci_high']:.4g}"
        table.add_row(*[f"{p[a]:g}" if isinstance(p[a], float) else str(p[a]) for a in axes],
                      value, ci, str(p["failures"]))
    console = Console()
    console.print(table)
    if plot is not None:
        console.print(f"wrote {plot}")


def _title(params: dict[str, Any]) -> str:
    c = make_config(**params)
    t = c.terrain
    return (f"{t.terrain} terrain, sigma = {t.terrain_sigma:g} m, alpha = {c.spine.alpha:g} deg, "
            f"kappa = {c.spine.kappa:g}, k = {c.spine.k:g} N/m, c = {c.spine.c:g} N s/m")


def _steps(value: float | None) -> str:
    """A number of front steps for the table, to 4 significant digits, or what an infinite one
    means (the mesh's ``null``)."""
    if value is None or not math.isfinite(value):
        return "infinite (mesh points without a path to failure)"
    return f"{value:.4g} front steps"


def _most_first(counts: dict[str, int]) -> list[tuple[str, int]]:
    """``counts``' items, the largest count first."""
    return sorted(counts.items(), key=lambda item: -item[1])


def _phase_row(out: dict[str, Any]) -> str:
    """How the mesh's chain moves the leg phase against the walker (docs/mesh.md), in mm."""
    from ..analysis.mesh import PHASE_LAG

    def mm(key: str) -> str:
        return "-" if out.get(key) is None else f"{1000 * out[key]:.3g} mm"

    return (f"the walker's step moves it {mm('phase_step_m')} (rms), the snapping to the "
            f"nearest point {mm('phase_snap_m')}; the chain {mm('phase_wander_m')} per "
            f"square-root step over {PHASE_LAG} steps; {mm('phase_empty_m')} of "
            f"{mm('leg_spacing_m')} holds no point")


def _summary(out: dict[str, Any]) -> list[tuple[str, str]]:
    """The result's rows for a reader (every number, unrounded, is in ``--json``)."""
    tol = f"rtol {out['rtol']:g}, atol {out['atol']:g}"
    if out["method"] == "mesh":
        return [("MFPT from the start", _steps(out["mfpt_steps"])),
                ("stationary MFPT", f"{_steps(out['mfpt_stationary'])} "
                                    f"(lambda2 = {out['lambda2']:.12g})"),
                ("mesh", f"{out['mesh_points']} points from {out['samples']} samples, "
                         f"{out['levels']} levels of the draws"),
                ("coarser mesh", f"{_steps(out['mfpt_steps_coarse'])} from the start "
                                 f"({out['mesh_points_coarse']} points)"),
                ("leg phase", _phase_row(out)),
                ("simulated", f"{out['steps_simulated']} steps, {out['kernel_s']:.3g} s "
                              f"of kernel time, {tol}")]
    if out["mfpt_steps"] is None:
        mfpt = (f"> {out['mfpt_lower']:.4g} front steps (no run failed: the 95 % lower "
                f"bound)")
    else:
        low, high = out["ci95"]
        mfpt = f"{out['mfpt_steps']:.4g} front steps (95 %: {low:.4g} .. {high:.4g})"
    failures = str(out["failures"])
    if out["modes"]:
        failures += ": " + ", ".join(f"{mode} {n}" for mode, n in _most_first(out["modes"]))
    rows = [("MFPT", mfpt),
            ("runs", f"{out['runs']} of at most {out['max_steps']} front steps, "
                     f"{out['steps']} steps in all"),
            ("failures", failures)]
    rows += [("causes" if i == 0 else "", f"{cause}: {n}")
             for i, (cause, n) in enumerate(_most_first(out["causes"]))]
    if out.get("memoryless") is not None:
        low, high = out["hazard_ratio_ci95"]
        ratio = "unbounded" if out["hazard_ratio"] is None else f"{out['hazard_ratio']:.3g}"
        high = "unbounded" if high is None else f"{high:.3g}"
        verdict = "memoryless" if out["memoryless"] else "not memoryless"
        rows.append(("later / earlier", f"{ratio} (95 %: {low:.3g} .. {high}), the chance of "
                                        f"failing per step after step "
                                        f"{out['hazard_split_step']} over before it: {verdict}"))
    rows.append(("simulated", f"{out['kernel_s']:.3g} s of kernel time, {tol}"))
    return rows


def _print(out: dict[str, Any], plot: Path | None) -> None:
    from rich.console import Console

    method = "mesh method" if out["method"] == "mesh" else "Monte Carlo"
    table = Table(title=f"mean first-passage time ({method})", show_header=False)
    for label, text in _summary(out):
        table.add_row(label, text)
    console = Console()
    console.print(table)
    if plot is not None:
        console.print(f"wrote {plot}")


def robustness(
    out: Annotated[Path, typer.Option(
        "--out", help="directory for the figures, the stores, robustness.json and report.md"
    )] = Path("robustness"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="a coarse version (3 sigmas, a 2 x 2 map, 8 runs of 100 steps)")] = False,
    runs: Annotated[int | None, typer.Option(
        "--runs", min=1, help="Monte Carlo runs per point (default: 40, --quick 8)")] = None,
    max_steps: Annotated[int | None, typer.Option(
        "--max-steps", min=1, help="front steps a run may take (default: 500, --quick 100)")
    ] = None,
    workers: WorkersOpt = None,
    no_progress: NoProgressOpt = False,
    force: Annotated[bool, typer.Option(
        "--force", help="write into a non-empty --out directory, overwriting its figures and "
                        "report and resuming its stores")] = False,
    preset: PresetOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
) -> None:
    """Does the spine make the walker robust? The MFPT on rough ground against sigma for five
    spines, over the Fig. 4 grid, and against k and c; figures and report.md
    (docs/robustness.md)."""
    import dataclasses

    from ..analysis.robustness import FULL, QUICK, run_study

    with interruptible(out_dir_interrupted(out, "runs (stores/)")):
        try:
            check_out_dir(out, force, "stores")
            check_workers("--workers", workers)
            params = gather_params(config, set_, preset)
            _refuse_run_settings(params, {
                "terrain_sigma": "the study sets it: its sigma axis and the map's sigma",
                "terrain_seed": "its runs walk on terrain_seed = 0, 1, ...",
                "max_steps_front": "give --max-steps"})
            make_config(**params)  # bad parameters: exit 2 before any work
            plan = QUICK if quick else FULL
            plan = dataclasses.replace(plan, runs=runs or plan.runs,
                                       max_steps=max_steps or plan.max_steps)
            note_compiling()
            numbers = run_study(out, params, plan, workers=workers, progress=not no_progress,
                                say=lambda text: err_console.print(escape(text)))
        except ParameterError as err:
            fail(str(err))
    from rich.console import Console

    console = Console()
    console.print(f"report written to {out / 'report.md'} ({len(numbers['spines'])} spines, "
                  f"{len(numbers['fig4'])} designs on the map)")


def register(app: typer.Typer) -> None:
    app.command()(mfpt)
    app.command()(robustness)

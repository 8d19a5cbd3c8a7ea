"""The ``spinewalk`` command line.

Every command takes the walker's parameters by MODEL.md name (``--set k=200``, ``--config
FILE.toml``); bad input prints one message and exits with code 2, never a traceback.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..model.params import ParameterError, load_toml, parse_assignment
from .plotting import SweepPlotOpt, check_run_plot, check_sweep_plot, write_sweep_plot

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Passive dynamic walking of a combined rimless wheel with a tensegrity "
                       "spine: simulate, sweep, analyse.")
err_console = Console(stderr=True, emoji=False)  # ":100:" in a grid spec is no emoji


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="print the version and exit")] = False,
) -> None:
    """Passive dynamic walking of a combined rimless wheel with a tensegrity spine."""
    if version:
        from .. import __version__

        typer.echo(f"spinewalk {__version__}")
        raise typer.Exit()

ConfigOpt = Annotated[Path | None, typer.Option("--config", help="TOML file of parameters "
                                                   "(MODEL.md names, flat or \\[walker]/\\[spine]/\\[run])")]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help="NAME=VALUE, repeatable, "
                                                     "e.g. --set k=200 --set cable=tension_only")]
AlphaOpt = Annotated[float | None, typer.Option("--alpha", help="angle between the rods [deg]")]
KappaOpt = Annotated[float | None, typer.Option("--kappa", help="d / L, where the rods cross")]
TEndOpt = Annotated[float | None, typer.Option("--t-end", help="simulated time [s]")]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON object on stdout")]


def fail(message: str) -> None:
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False)
    raise typer.Exit(code=2)


def gather_params(config: Path | None, sets: list[str] | None, **named: Any) -> dict[str, Any]:
    """Parameters from --config, then --set, then the named flags (later wins)."""
    params: dict[str, Any] = {}
    if config is not None:
        params.update(load_toml(config))
    for text in sets or []:
        name, value = parse_assignment(text)
        params[name] = value
    params.update({k: v for k, v in named.items() if v is not None})
    return params


def json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(json_ready(obj)) + "\n")


def summary_table(summary: dict[str, Any], title: str) -> Table:
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("measure")
    table.add_column("value", justify="right")
    for key, value in summary.items():
        if isinstance(value, float):
            text = f"{value:.6g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3e}"
        else:
            text = "none" if value is None else str(value)
        table.add_row(key, text)
    return table


@app.command()
def simulate(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    t_end: TEndOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="save the time series and events "
                                                "(.nc netCDF4 or .csv)")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="write the paper's Fig. 5/6 "
                                                 "for this run (PNG, PDF or SVG)")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate one run (default: the paper's best point, 40 s) and print its summary."""
    from ..simulate import simulate as run_simulation

    try:
        params = gather_params(config, set_, alpha=alpha, kappa=kappa, t_end=t_end)
        if out is not None and out.suffix.lower() not in (".nc", ".csv"):
            raise ParameterError(f"--out must end in .nc or .csv, got '{out.name}'")
        if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
            raise ParameterError(f"--plot must end in .png, .pdf or .svg, got '{plot.name}'")
        check_run_plot(plot, params)
        traj = run_simulation(**params)
    except ParameterError as err:
        fail(str(err))
    summary = traj.summary()
    if out is not None:
        if out.suffix.lower() == ".nc":
            traj.to_netcdf(out)
        else:
            traj.to_csv(out)
    if plot is not None:
        from ..plots.figures import trajectory_figure

        trajectory_figure(traj, plot)
    if as_json:
        print_json(summary)
        return
    console = Console()
    c = traj.config
    console.print(summary_table(summary, f"spinewalk: alpha = {c.spine.alpha:g} deg, "
                                         f"kappa = {c.spine.kappa:g}, t_end = {c.run.t_end:g} s"))
    for path, what in ((out, "time series"), (plot, "figure")):
        if path is not None:
            console.print(f"{what} written to {path}")


# ---- studies: sweep and reproduce (spinewalk.sweep, spinewalk.reproduce) ------------------------

GridOpt = Annotated[list[str] | None, typer.Option(
    "--grid", help="NAME=start:stop:step (stop included) or NAME=v1,v2,...; repeatable, one "
                   "dimension each; fractions allowed, e.g. --grid kappa=1/15:14/15:1/15")]
StoreOpt = Annotated[Path | None, typer.Option(
    "--store", help="Zarr store written as chunks finish; an existing one is resumed (alone, "
                    "--store PATH resumes the sweep recorded in it)")]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="local worker processes (default: all cores; 1: in this process)")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786")]
DaskLocalOpt = Annotated[int | None, typer.Option(
    "--dask-local", help="start a Dask LocalCluster with this many workers")]


def _sweep_report(ds, store: Path | None) -> dict[str, Any]:
    from ..studies.sweep import best_point, outcome_counts, pending_points

    wall = float(ds.attrs.get("wall_time_s", 0.0))
    computed = int(ds.attrs.get("points_computed_now", 0))
    return {
        "dims": {d: int(ds.sizes[d]) for d in ds["outcome"].dims},
        "points": int(ds["outcome"].size),
        "computed_now": computed,
        "resumed": int(ds.attrs.get("points_resumed", 0)),
        "pending": pending_points(ds),
        "outcomes": outcome_counts(ds),
        "fastest": best_point(ds, "speed_mps", "max"),
        "slowest": best_point(ds, "speed_mps", "min"),
        "chunk_retries": int(ds.attrs.get("chunk_retries", 0)),
        "executor": ds.attrs.get("executor"),
        "wall_time_s": wall,
        "points_per_s": computed / wall if wall > 0 and computed else None,
        "store": None if store is None else str(store),
    }


@app.command()
def sweep(
    grid: GridOpt = None,
    grid_file: Annotated[Path | None, typer.Option(
        "--grid-file", help="TOML file with a \\[grid] table of axes (lists, 'start:stop:step' "
                            "or {start, stop, step}) and any parameters beside it")] = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    store: StoreOpt = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    dask_local: DaskLocalOpt = None,
    chunk_size: Annotated[int | None, typer.Option(
        "--chunk-size", help="points per chunk of work and of the store (default: ~8 chunks "
                             "per worker, at most 256)")] = None,
    export: Annotated[list[Path] | None, typer.Option(
        "--export", help="when finished, also write the result to .nc (netCDF) or .csv; "
                         "repeatable")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="no progress bar")] = False,
    plot: SweepPlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Sweep any parameters over a grid; summaries of every point as an xarray Dataset, streamed
    to a resumable Zarr store, on local processes or a Dask cluster."""
    from ..studies.sweep import SweepError, load_sweep_toml, parse_grid_spec, run_sweep, sweep_of_store
    from ..studies.sweep import export as export_result

    try:
        axes: dict[str, list] = {}
        base: dict[str, Any] = {}
        if grid_file is not None:
            axes, base = load_sweep_toml(grid_file)
        base.update(gather_params(config, set_))
        seen: set[str] = set()
        for text in grid or []:
            name, values = parse_grid_spec(text)
            if name in seen:
                raise ParameterError(f"--grid '{name}' is given twice")
            seen.add(name)
            axes[name] = values
        for path in export or []:
            if path.suffix.lower() not in (".nc", ".csv"):
                raise ParameterError(f"--export must end in .nc or .csv, got '{path.name}'")
        if not axes:
            if store is None or not store.exists():
                raise ParameterError("nothing to sweep: give --grid NAME=SPEC (or --grid-file), "
                                     "or --store PATH of an existing sweep to resume it")
            recorded = sweep_of_store(store)
            axes, base = recorded.axes, {**recorded.base, **base}
        check_sweep_plot(plot, axes)
        ds = run_sweep(axes, base, store=store, workers=workers, scheduler=scheduler,
                       dask_local=dask_local, chunk_size=chunk_size,
                       progress=not no_progress and not as_json)
        for path in export or []:
            export_result(ds, path)
        write_sweep_plot(ds, plot)
    except ParameterError as err:
        fail(str(err))
    except SweepError as err:
        err_console.print(f"[bold red]error:[/] {escape(str(err))}", highlight=False)
        raise typer.Exit(code=1) from None
    except KeyboardInterrupt:
        hint = f"; spinewalk sweep --store {store} resumes it" if store is not None else ""
        err_console.print(f"interrupted: every finished chunk is kept{hint}")
        raise typer.Exit(code=130) from None
    report = _sweep_report(ds, store)
    if as_json:
        print_json(report)
        return
    console = Console()
    table = Table(title="spinewalk sweep over " + " x ".join(
        f"{d} ({n})" for d, n in report["dims"].items()), header_style="bold")
    table.add_column("measure")
    table.add_column("value", justify="right")
    rows = [("points", report["points"]), ("computed now", report["computed_now"]),
            ("resumed from the store", report["resumed"]), ("pending", report["pending"])]
    rows += [(f"outcome: {k}", v) for k, v in report["outcomes"].items()]
    for key in ("fastest", "slowest"):
        point = report[key]
        if point:
            where = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                              for k, v in point.items() if k != "speed_mps")
            rows.append((f"{key} walking point", f"{point['speed_mps']:.6g} m/s at {where}"))
    rows += [("chunk retries", report["chunk_retries"]), ("executor", report["executor"]),
             ("wall time", f"{report['wall_time_s']:.3f} s")]
    if report["points_per_s"]:
        rows.append(("points per second", f"{report['points_per_s']:.1f}"))
    for key, value in rows:
        table.add_row(key, str(value))
    console.print(table)
    written = ([store] if store is not None else []) + list(export or []) + ([plot] if plot else [])
    for path in written:
        console.print(f"written: {path}")


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(
        "--out", help="directory for the figures, the GIF, the sweep stores and report.md"
    )] = Path("reproduction"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="a coarse version in under a minute")] = False,
    workers: WorkersOpt = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="no progress bars")] = False,
) -> None:
    """Regenerate the paper's Fig. 4-8 with this model and MODEL.md's defaults, an animation at
    the best point, and report.md setting each claim of the paper against what the model shows."""
    from ..studies.reproduce import reproduce as run_reproduction

    try:
        result = run_reproduction(out, quick=quick, workers=workers, progress=not no_progress)
    except ParameterError as err:
        fail(str(err))
    console = Console()
    console.print(f"report written to {result.report}")
    for path in result.files:
        console.print(f"  {path}")


# ---- gait analysis: limit cycles, continuation, basins, spine modes (spinewalk.gait, ...) -------

PeriodOpt = Annotated[int, typer.Option("--period", min=1, max=10,
                                        help="period of the cycle in front steps")]
PlotOpt = Annotated[Path | None, typer.Option("--plot", help="write a figure (PNG, PDF or SVG)")]


def _check_plot(plot: Path | None) -> None:
    if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise ParameterError(f"--plot must end in .png, .pdf or .svg, got '{plot.name}'")


def _fmt(value: float) -> str:
    return f"{value:.10g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3e}"


def _cycle_tables(cycle, title: str) -> list[Table]:
    d = cycle.to_dict()
    summary = {
        "period": d["period"], "stable": d["stable"], "speed_mps": d["speed_mps"],
        "step_period_s": d["step_period_s"], "gap_m": d["gap_m"],
        "spectral_radius": d["spectral_radius"], "multiplier_error": d["multiplier_error"],
        "newton_residuals": ", ".join(f"{r:.2e}" for r in d["newton_residuals"]),
        "map_evaluations": d["n_map_evaluations"], "min_normal_force_N": d["min_normal_force_N"],
        "time_s": d["elapsed_s"],
    }
    if d["minimal_period"] != d["period"]:
        summary["minimal_period"] = d["minimal_period"]
    point = Table(title="fixed point (right after the front touchdown)", header_style="bold")
    point.add_column("coordinate")
    point.add_column("value", justify="right")
    for name, value in d["fixed_point"].items():
        point.add_row(name, _fmt(value))
    mult = Table(title="Floquet multipliers", header_style="bold")
    for col in ("re", "im", "|mu|", "neutral"):
        mult.add_column(col, justify="right")
    for (re, im), mod, neutral in zip(d["multipliers"], d["multiplier_moduli"], d["neutral"]):
        mult.add_row(f"{re:.8f}", f"{im:.8f}", f"{mod:.8f}", "yes" if neutral else "")
    return [summary_table(summary, title), point, mult]


@app.command()
def gait(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    t_end: Annotated[float | None, typer.Option(
        "--t-end", help="simulated time of the guess run [s]")] = None,
    period: PeriodOpt = 1,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """The limit cycle (Newton shooting on the return map at the front touchdown) with its
    Floquet multipliers, from a simulated guess; finds unstable cycles too."""
    from ..analysis.gait import limit_cycle

    try:
        _check_plot(plot)
        params = gather_params(config, set_, alpha=alpha, kappa=kappa, t_end=t_end)
        cycle = limit_cycle(params, period)
    except ParameterError as err:
        fail(str(err))
    if plot is not None:
        from ..plots.figures import multipliers_figure

        multipliers_figure(cycle, plot)
    if as_json:
        print_json(cycle.to_dict())
        return
    console = Console()
    c = cycle.config
    for table in _cycle_tables(cycle, f"spinewalk gait: period-{period} cycle at alpha = "
                                      f"{c.spine.alpha:g} deg, kappa = {c.spine.kappa:g}"):
        console.print(table)
    console.print(f"multipliers: {cycle.method}")
    if plot is not None:
        console.print(f"figure written to {plot}")


@app.command("continue")
def continue_(
    param: Annotated[str, typer.Argument(help="parameter to continue in: MODEL.md name "
                                              "(alpha, kappa, k, c, phi, m_l, ...) or mass_ratio")],
    to: Annotated[float, typer.Option("--to", help="continue towards this value")],
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    period: PeriodOpt = 1,
    max_points: Annotated[int, typer.Option("--max-points", min=2,
                                            help="most points on the branch")] = 200,
    ds: Annotated[float, typer.Option("--ds", help="first arclength step (relative)")] = 0.02,
    ds_max: Annotated[float, typer.Option("--ds-max", help="largest arclength step")] = 0.1,
    switch: Annotated[bool, typer.Option("--switch", help="at the first period doubling, also "
                                                          "continue the doubled branch")] = False,
    brute: Annotated[int, typer.Option("--brute", min=0, help="brute-force diagram with this "
                                       "many runs over the branch's range (0: none)")] = 0,
    follow: Annotated[bool, typer.Option("--follow", help="brute force: each run starts where "
                                         "the previous one ended (default: from Eq. 22)")] = False,
    coordinate: Annotated[str, typer.Option("--coordinate", help="section coordinate drawn")] =
    "dtheta_f",
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Pseudo-arclength continuation of a cycle in one parameter, with fold, period-doubling and
    Neimark-Sacker detection; optionally the doubled branch and a brute-force diagram."""
    import numpy as np

    from ..analysis.gait import SECTION_COORDS, brute_force, continuation, switch_at_period_doubling

    try:
        _check_plot(plot)
        if coordinate not in SECTION_COORDS:
            raise ParameterError(f"--coordinate must be one of {', '.join(SECTION_COORDS)}")
        params = gather_params(config, set_, alpha=alpha, kappa=kappa)
        branch = continuation(params, param, to, period=period, max_points=max_points, ds=ds,
                              ds_max=ds_max)
        branches = [branch]
        if switch:
            pd = next((b for b in branch.bifurcations if b.kind == "period_doubling"), None)
            if pd is None:
                raise ParameterError("--switch: no period doubling on the branch")
            branches.append(switch_at_period_doubling(branch, pd, max_points=max_points))
        diagram = None
        if brute:
            lo = min(min(b.values) for b in branches)
            hi = max(max(b.values) for b in branches)
            start = branch.cycle(int(np.argmin(branch.values))) if follow else None
            diagram = brute_force(param, np.linspace(lo, hi, brute), params, start=start,
                                  follow=follow)
    except ParameterError as err:
        fail(str(err))
    if plot is not None:
        from ..plots.figures import bifurcation_diagram

        bifurcation_diagram(branches, diagram, coordinate, path=plot)
    out = {"branches": [b.to_dict() for b in branches]}
    if diagram is not None:
        out["brute_force"] = diagram.to_dict()
    if as_json:
        print_json(out)
        return
    console = Console()
    for b in branches:
        stable = b.stable
        summary = {"period": b.period, "points": len(b),
                   "range": f"{min(b.values):.6g} .. {max(b.values):.6g}",
                   "stable points": int(stable.sum()), "end": b.end_reason,
                   "map evaluations": b.n_map_evaluations, "time_s": b.elapsed_s}
        console.print(summary_table(summary, f"spinewalk continue: period-{b.period} branch "
                                             f"in {b.param}"))
        if b.bifurcations:
            table = Table(title="bifurcations", header_style="bold")
            for col in ("kind", b.param, "critical multiplier", "error"):
                table.add_column(col, justify="right")
            for x in b.bifurcations:
                crit = "" if np.isnan(x.critical.real) else \
                    f"{x.critical.real:.6f}{x.critical.imag:+.6f}i"
                err = "" if not np.isfinite(x.multiplier_error) else f"{x.multiplier_error:.1e}"
                table.add_row(x.kind, f"{x.value:.8g}", crit, err)
            console.print(table)
    if plot is not None:
        console.print(f"figure written to {plot}")


@app.command()
def basin(
    x: Annotated[str, typer.Option("--x", help="NAME=start:stop:step or NAME=v1,v2,...; NAME in "
                                   "dtheta_r, dtheta_f, dgamma_r, dgamma_f, gamma_r, gamma_f, "
                                   "spread [deg], theta_r, theta_f")] = "dtheta_r=0.5:4:0.25",
    y: Annotated[str, typer.Option("--y", help="the second axis, as --x")] = "dtheta_f=0.5:4:0.25",
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    t_end: TEndOpt = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="worker processes (default 1: in this process)")] = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Basins of attraction: which gait (cycle, by period and foot gap) or failure each start
    reaches, over a grid of two start quantities about the paper's Eq. 22."""
    from ..analysis.basins import basin as run_basin
    from ..studies.sweep import parse_values

    try:
        _check_plot(plot)
        params = gather_params(config, set_, alpha=alpha, kappa=kappa, t_end=t_end)
        axes = []
        for option, text in (("--x", x), ("--y", y)):
            name, sep, spec = text.partition("=")
            if not sep:
                raise ParameterError(f"{option} must be NAME=SPEC, e.g. dtheta_r=0.5:4:0.25")
            axes.append((name.strip(), [float(v) for v in parse_values(name.strip(), spec)]))
        result = run_basin(params, axes[0], axes[1], workers=workers)
    except ParameterError as err:
        fail(str(err))
    if plot is not None:
        from ..plots.figures import basin_figure

        basin_figure(result, plot)
    if as_json:
        print_json(result.to_dict())
        return
    console = Console()
    table = Table(title=f"spinewalk basin over {result.x_name} ({len(result.x_values)}) x "
                        f"{result.y_name} ({len(result.y_values)})", header_style="bold")
    for col in ("class", "starts", "share"):
        table.add_column(col, justify="right")
    for c in result.classes:
        table.add_row(c.name, str(c.count), f"{c.count / result.labels.size:.1%}")
    console.print(table)
    console.print(f"{result.labels.size} starts in {result.elapsed_s:.2f} s")
    if plot is not None:
        console.print(f"figure written to {plot}")


@app.command()
def modes(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    dofs: Annotated[str, typer.Option("--dofs", help="all: wheels and rods (4 modes); spine: "
                                      "rods only, wheels held (2)")] = "all",
    gravity: Annotated[bool, typer.Option("--gravity", help="include gravity's stiffness "
                                          "(the rest shape is not its equilibrium)")] = False,
    grid: Annotated[list[str] | None, typer.Option(
        "--grid", help="resonance study: --grid alpha=SPEC --grid kappa=SPEC (as spinewalk "
                       "sweep), speed against mode / step frequency")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="worker processes of the study's sweep")] = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Linearised spine modes about the rest shape (wheels in stance) against the gait's step
    frequency; with --grid, the alpha x kappa resonance study."""
    import numpy as np

    from ..analysis.modes import resonance_report, resonance_study, spine_modes
    from ..studies.sweep import parse_grid_spec

    try:
        _check_plot(plot)
        params = gather_params(config, set_, alpha=alpha, kappa=kappa)
        if grid:
            axes = dict(parse_grid_spec(text) for text in grid)
            if set(axes) != {"alpha", "kappa"}:
                raise ParameterError("--grid needs exactly the two axes alpha and kappa")
            base = {k: v for k, v in params.items() if k not in axes}
            study = resonance_study(axes["alpha"], axes["kappa"], base, workers=workers,
                                    progress=not as_json)
            report = resonance_report(study)
        else:
            result = spine_modes(params, dofs=dofs, gravity=gravity)
            step_f = None
            why = None
            try:
                from ..analysis.gait import limit_cycle

                step_f = 1.0 / limit_cycle(params).step_period_s
            except ParameterError as err:
                why = str(err)
    except ParameterError as err:
        fail(str(err))
    console = Console()
    if grid:
        if plot is not None:
            from ..plots.figures import resonance_figure

            resonance_figure(study, plot)
        if as_json:
            print_json(report)
            return
        table = Table(title=f"spinewalk modes: resonance over alpha x kappa "
                            f"({report['n_walking']} of {report['n_points']} walk)",
                      header_style="bold")
        for col in ("mode", "r = f / f_step", "r, fastest 10 %", "rho(speed, r)",
                    "rho(speed, |log r|)", "rho(speed, f)"):
            table.add_column(col, justify="right")
        for name, m in report.get("modes", {}).items():
            table.add_row(name, f"{m['ratio_range'][0]:.2f}..{m['ratio_range'][1]:.2f}",
                          f"{m['fastest_ratio_range'][0]:.2f}..{m['fastest_ratio_range'][1]:.2f}",
                          f"{m['spearman_speed_ratio']:+.2f}",
                          f"{m['spearman_speed_abs_log_ratio']:+.2f}",
                          f"{m['spearman_speed_frequency']:+.2f}")
        console.print(table)
        console.print("rho: Spearman rank correlation over the walking points")
        if "fastest" in report:
            f = report["fastest"]
            console.print(f"fastest: {f['speed_mps']:.4f} m/s at alpha = {f['alpha']:g}, "
                          f"kappa = {f['kappa']:g}")
        if plot is not None:
            console.print(f"figure written to {plot}")
        return
    if plot is not None:
        from ..plots.figures import modes_figure

        modes_figure(result, step_f, plot)
    d = result.to_dict(step_f)
    if why is not None:
        d["step_frequency_note"] = why
    if as_json:
        print_json(d)
        return
    table = Table(title=f"spinewalk modes about the rest shape ({', '.join(result.dofs)})",
                  header_style="bold")
    for col in ("mode", "frequency [Hz]", "ratio to step", "damping ratio", "shape"):
        table.add_column(col, justify="right")
    for j, label in enumerate(result.labels):
        f = result.frequencies_hz[j]
        ratio = "" if step_f is None or not f > 0 else f"{f / step_f:.3f}"
        zeta = result.damping_ratio[j]
        shape = " ".join(f"{v:+.2f}" for v in result.shape(j))
        table.add_row(label, "unstable" if np.isnan(f) else f"{f:.4f}", ratio,
                      "" if np.isnan(zeta) else f"{zeta:.3f}", shape)
    console.print(table)
    if step_f is not None:
        console.print(f"step frequency of the gait: {step_f:.4f} Hz")
    else:
        console.print(f"no step frequency: {why}")
    if plot is not None:
        console.print(f"figure written to {plot}")


from . import animate as _animate  # noqa: E402  (registers `spinewalk animate`)


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    app()

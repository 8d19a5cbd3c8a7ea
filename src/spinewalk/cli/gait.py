"""Gait analysis: ``gait`` (limit cycles), ``continue`` (continuation), ``basin`` (basins of
attraction) and ``modes`` (spine modes); spinewalk.analysis does the work."""

from __future__ import annotations

import math
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from ..model.params import ParameterError, make_config
from .common import (
    FIGURE_SUFFIXES,
    AlphaOpt,
    ConfigOpt,
    JsonOpt,
    KappaOpt,
    PeriodOpt,
    PlotOpt,
    PresetOpt,
    SetOpt,
    TEndOpt,
    assignments,
    check_finite,
    check_output,
    check_positive,
    check_workers,
    fail,
    fmt,
    gather_params,
    interruptible,
    note_compiling,
    param_help,
    print_json,
    summary_table,
)
from .feedback import (
    FeedbackOnOpt,
    FeedbackOpt,
    GainOpt,
    QOpt,
    ROpt,
    VRefOpt,
    check_feedback,
    close_loop,
    closed_loop_tables,
)
from .simulate import changed_parameters


def _cycle_tables(cycle, title: str, sensitivity: dict[str, Any],
                  multipliers: bool = True) -> list[Table]:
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
    if sensitivity["gsn"] is None:
        summary["gsn"] = None
    else:
        summary.update({k: sensitivity[k] for k in ("gsn", "gsn_period", "gsn_step_length")})
    point = Table(title="fixed point (right after the front touchdown)", header_style="bold")
    point.add_column("coordinate")
    point.add_column("value", justify="right")
    for name, value in d["fixed_point"].items():
        point.add_row(name, fmt(value))
    mult = Table(title="Floquet multipliers", header_style="bold")
    for col in ("re", "im", "|mu|", "neutral"):
        mult.add_column(col, justify="right")
    for (re, im), mod, neutral in zip(d["multipliers"], d["multiplier_moduli"], d["neutral"]):
        mult.add_row(f"{re:.8f}", f"{im:.8f}", f"{mod:.8f}", "yes" if neutral else "")
    return [summary_table(summary, title), point, *([mult] if multipliers else [])]


def gait(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    t_end: Annotated[float | None, typer.Option(
        "--t-end", help=param_help("t_end", "simulated time of the guess run [s]"))] = None,
    period: PeriodOpt = 1,
    jacobian: Annotated[str, typer.Option(
        "--jacobian", help="how the return map's Jacobian is computed: variational (the "
                           "variational equations with saltation matrices, exact to the "
                           "integration error) or fd (central finite differences, a check); "
                           "default variational")] = "variational",
    feedback: FeedbackOpt = None,
    feedback_on: FeedbackOnOpt = None,
    q: QOpt = None,
    r: ROpt = None,
    gain: GainOpt = None,
    v_ref: VRefOpt = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """The limit cycle (Newton shooting on the return map at the front touchdown) with its
    Floquet multipliers, from a simulated guess; finds unstable cycles too. With it the gait
    sensitivity norm (Hobbelen and Wisse 2007): the cycle's response to one front touchdown
    offset epsilon R on the step terrain, GSN = sqrt(sum_n sum_indicators ((g_n - g_inf) /
    epsilon)^2) over the front's step period and the hubs' midpoint step length, each relative
    to the cycle's (gsn, and its parts gsn_period and gsn_step_length; docs/gait.md). With
    --feedback, a step-to-step feedback law built about that cycle and the closed loop's cycle
    with its multipliers beside the open loop's (JSON: closed_loop; docs/how-to/control.md); its
    --plot draws both loops' multipliers."""
    from ..analysis.gait import JACOBIANS, limit_cycle

    with interruptible():
        try:
            check_output(plot, "--plot", FIGURE_SUFFIXES)
            if jacobian not in JACOBIANS:
                raise ParameterError(f"--jacobian must be one of {', '.join(JACOBIANS)}, got "
                                     f"'{jacobian}'")
            params = gather_params(config, set_, preset, alpha=alpha, kappa=kappa, t_end=t_end)
            request = check_feedback(feedback, feedback_on, q, r, gain, v_ref, period,
                                     make_config(**params))
            note_compiling()
            cycle = limit_cycle(params, period, jacobian=jacobian)
            sensitivity = _sensitivity(cycle)
            closed = None if request is None else close_loop(cycle, request)
        except ParameterError as err:
            fail(str(err))
        if plot is not None:
            from ..plots.figures import multipliers_figure

            multipliers_figure(cycle, plot, closed=None if closed is None else closed.closed)
    if as_json:
        out = {**cycle.to_dict(), **sensitivity}
        if closed is not None:
            out["closed_loop"] = closed.to_dict()
        print_json(out)
        return
    _print_cycle(cycle, period, plot, sensitivity, closed)


def _sensitivity(cycle) -> dict[str, Any]:
    """The cycle's gait sensitivity norm for the output, or why it has none (a cycle that is
    not stable, or of period > 1): then gsn is None and gsn_note says why. The cycle itself is
    reported either way."""
    from ..analysis.sensitivity import gait_sensitivity

    try:
        return gait_sensitivity(cycle=cycle).to_dict()
    except ParameterError as err:
        return {"gsn": None, "gsn_period": None, "gsn_step_length": None, "gsn_note": str(err)}


def _print_cycle(cycle, period: int, plot, sensitivity: dict[str, Any], closed=None) -> None:
    console = Console()
    changed = changed_parameters(cycle.config)
    title = f"spinewalk gait: period-{period} cycle at " + (
        assignments(changed) if changed else "the model's defaults")
    tables = _cycle_tables(cycle, title, sensitivity, multipliers=closed is None)
    if closed is not None:
        tables += closed_loop_tables(closed, cycle.to_dict())
    for table in tables:
        console.print(table)
    console.print(f"multipliers: {cycle.method}")
    if closed is not None:
        console.print("closed loop: eigenvalues of the Jacobian of the map of (z, m) (and the "
                      "last step's period, for the speed law) by the chain rule: the open "
                      "loop's exact Jacobian, the corrections' columns by central differences "
                      "(docs/model.md, Feedback controllers)")
    if sensitivity["gsn"] is None:
        console.print(f"no gait sensitivity norm: {sensitivity['gsn_note']}")
    else:
        console.print("gsn: the gait sensitivity norm, the response of the step period and the "
                      "midpoint step length to one front touchdown offset (docs/gait.md)")
    if plot is not None:
        console.print(f"figure written to {plot}")


def check_continuation(params: dict[str, Any], param: str, to: float, ds: float,
                       ds_max: float) -> None:
    """A continuation must have somewhere to go: a finite end value that differs from the start
    and that the parameter may take (the model's own ranges), and positive finite steps."""
    from ..analysis.gait import param_value

    check_finite("--to", to)
    check_positive("--ds", ds)
    check_positive("--ds-max", ds_max)
    config = make_config(**params)
    start = param_value(config, param)
    if to == start:
        raise ParameterError(f"--to {to:g} is the start value of {param}; give another end value "
                             f"(set the start with --set {param}=VALUE)")
    try:
        if param == "mass_ratio":
            if not to > 0:
                raise ParameterError(f"mass_ratio = m / m_l must be > 0; got {to:g}")
            make_config(config, m_l=config.walker.m / to)
        else:
            make_config(config, **{param: to})
    except ParameterError as err:
        raise ParameterError(f"--to {to:g} is outside what {param} may take: {err}") from None


ContinueParamArg = Annotated[str, typer.Argument(
    help="parameter to continue in: docs/model.md name (alpha, kappa, k, c, phi, m_l, ...), "
         "mass_ratio, or an amplitude or phase of the phase controller (A_bottom, psi_top, "
         "T_rear, ...)")]
ToOpt = Annotated[float, typer.Option("--to", help="continue towards this value (in the "
                                                   "parameter's unit, see spinewalk params)")]
MaxPointsOpt = Annotated[int, typer.Option("--max-points", min=2, help="most points on the branch")]
DsOpt = Annotated[float, typer.Option("--ds", help="first arclength step (relative) [-]")]
DsMaxOpt = Annotated[float, typer.Option("--ds-max", help="largest arclength step [-]")]
SwitchOpt = Annotated[bool, typer.Option("--switch", help="at the first period doubling, also "
                                                          "continue the doubled branch")]
BruteOpt = Annotated[int, typer.Option("--brute", min=0, help="brute-force diagram with this "
                                       "many runs over the branch's range (0: none)")]
FollowOpt = Annotated[bool, typer.Option("--follow", help="brute force: each run starts where "
                                         "the previous one ended (default: from Eq. 22)")]
CoordinateOpt = Annotated[str, typer.Option("--coordinate", help="section coordinate drawn")]


def continue_(
    param: ContinueParamArg,
    to: ToOpt,
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    period: PeriodOpt = 1,
    max_points: MaxPointsOpt = 200,
    ds: DsOpt = 0.02,
    ds_max: DsMaxOpt = 0.1,
    switch: SwitchOpt = False,
    brute: BruteOpt = 0,
    follow: FollowOpt = False,
    coordinate: CoordinateOpt = "dtheta_f",
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Pseudo-arclength continuation of a cycle in one parameter, with fold, period-doubling and
    Neimark-Sacker detection; optionally the doubled branch and a brute-force diagram."""
    from ..analysis.gait import SECTION_COORDS

    with interruptible():
        try:
            check_output(plot, "--plot", FIGURE_SUFFIXES)
            if coordinate not in SECTION_COORDS:
                raise ParameterError(f"--coordinate must be one of {', '.join(SECTION_COORDS)}")
            params = gather_params(config, set_, preset, alpha=alpha, kappa=kappa)
            check_continuation(params, param, to, ds, ds_max)
            note_compiling()
            branches = _branches(params, param, to, period, max_points, ds, ds_max, switch)
            diagram = _brute_diagram(branches, param, params, brute, follow) if brute else None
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
    _print_branches(branches, plot)


def _branches(params: dict[str, Any], param: str, to: float, period: int, max_points: int,
              ds: float, ds_max: float, switch: bool) -> list:
    """The continued branch and, with ``switch``, the doubled one from its first period
    doubling."""
    from ..analysis.gait import continuation, switch_at_period_doubling

    branch = continuation(params, param, to, period=period, max_points=max_points, ds=ds,
                          ds_max=ds_max)
    branches = [branch]
    if switch:
        pd = next((b for b in branch.bifurcations if b.kind == "period_doubling"), None)
        if pd is None:
            raise ParameterError("--switch: no period doubling on the branch")
        branches.append(switch_at_period_doubling(branch, pd, max_points=max_points))
    return branches


def _brute_diagram(branches: list, param: str, params: dict[str, Any], n_runs: int, follow: bool):
    """The brute-force diagram over the branches' range of their parameter (``follow``: from
    the first branch's cycle at its lowest value, each run where the last one ended)."""
    import numpy as np

    from ..analysis.gait import brute_force

    first = branches[0]
    lo = min(min(b.values) for b in branches)
    hi = max(max(b.values) for b in branches)
    start = first.cycle(int(np.argmin(first.values))) if follow else None
    return brute_force(param, np.linspace(lo, hi, n_runs), params, start=start, follow=follow)


def _print_branches(branches: list, plot) -> None:
    import numpy as np

    console = Console()
    for b in branches:
        summary = {"period": b.period, "points": len(b),
                   "range": f"{min(b.values):.6g} .. {max(b.values):.6g}",
                   "stable points": int(b.stable.sum()), "end": b.end_reason,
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


def basin_axis(option: str, text: str) -> tuple[str, list[float]]:
    """``NAME=SPEC`` of a basin axis: finite numbers only (the axes are start quantities)."""
    from ..studies.sweep import parse_values

    name, sep, spec = text.partition("=")
    if not sep:
        raise ParameterError(f"{option} must be NAME=SPEC, e.g. dtheta_r=0.5:4:0.25")
    name = name.strip()
    values = []
    for v in parse_values(name, spec):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"{option} {text}: '{v}' is not a finite number")
        values.append(float(v))
    return name, values


def basin(
    x: Annotated[str, typer.Option("--x", help="NAME=start:stop:step or NAME=v1,v2,...; NAME in "
                                   "dtheta_r, dtheta_f, dgamma_r, dgamma_f [rad/s], gamma_r, "
                                   "gamma_f, theta_r, theta_f [rad], spread [deg]")] =
    "dtheta_r=0.5:4:0.25",
    y: Annotated[str, typer.Option("--y", help="the second axis, as --x")] = "dtheta_f=0.5:4:0.25",
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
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

    with interruptible():
        try:
            check_output(plot, "--plot", FIGURE_SUFFIXES)
            check_workers("--workers", workers)
            params = gather_params(config, set_, preset, alpha=alpha, kappa=kappa, t_end=t_end)
            make_config(**params)
            axes = [basin_axis("--x", x), basin_axis("--y", y)]
            note_compiling()
            result = run_basin(params, axes[0], axes[1], workers=workers)
        except ParameterError as err:
            fail(str(err))
        if plot is not None:
            from ..plots.figures import basin_figure

            basin_figure(result, plot)
    if as_json:
        print_json(result.to_dict())
        return
    _print_basin(result, plot)


def _print_basin(result, plot) -> None:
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


def _check_resonance_grid(texts: list[str], params: dict[str, Any]) -> dict[str, list]:
    from ..studies.sweep import parse_grid_spec

    axes = dict(parse_grid_spec(text) for text in texts)
    if set(axes) != {"alpha", "kappa"}:
        raise ParameterError("--grid needs exactly the two axes alpha and kappa")
    for name, values in axes.items():
        for v in values:
            try:
                make_config(**{**params, name: v})
            except ParameterError as err:
                raise ParameterError(f"--grid {name}: {err}") from None
    return axes


DofsOpt = Annotated[str, typer.Option("--dofs", help="all: wheels and rods (4 modes); spine: "
                                      "rods only, wheels held (2)")]
GravityOpt = Annotated[bool, typer.Option("--gravity", help="include gravity's stiffness "
                                          "(the rest shape is not its equilibrium)")]
ResonanceGridOpt = Annotated[list[str] | None, typer.Option(
    "--grid", help="resonance study: --grid alpha=SPEC --grid kappa=SPEC (as spinewalk "
                   "sweep), speed against mode / step frequency; default: none")]
StudyWorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="worker processes of the study's sweep (default: all cores)")]


def modes(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    dofs: DofsOpt = "all",
    gravity: GravityOpt = False,
    grid: ResonanceGridOpt = None,
    workers: StudyWorkersOpt = None,
    plot: PlotOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Linearised spine modes about the rest shape (wheels in stance) against the gait's step
    frequency; with --grid, the alpha x kappa resonance study."""
    with interruptible():
        try:
            check_output(plot, "--plot", FIGURE_SUFFIXES)
            check_workers("--workers", workers)
            params = gather_params(config, set_, preset, alpha=alpha, kappa=kappa)
            make_config(**params)
            if grid:
                study, report = _resonance(grid, params, workers, progress=not as_json)
            else:
                result, step_f, why = _modes_and_step(params, dofs, gravity)
        except ParameterError as err:
            fail(str(err))
        if plot is not None:
            if grid:
                from ..plots.figures import resonance_figure

                resonance_figure(study, plot)
            else:
                from ..plots.figures import modes_figure

                modes_figure(result, step_f, plot)
    if grid:
        _print_resonance(report, as_json, plot)
    else:
        _print_modes(result, step_f, why, as_json, plot)


def _resonance(grid: list[str], params: dict[str, Any], workers: int | None, progress: bool):
    """(the alpha x kappa resonance study, its report) over the --grid axes, the other
    parameters fixed."""
    from ..analysis.modes import resonance_report, resonance_study

    axes = _check_resonance_grid(grid, params)
    base = {k: v for k, v in params.items() if k not in axes}
    note_compiling()
    study = resonance_study(axes["alpha"], axes["kappa"], base, workers=workers,
                            progress=progress)
    return study, resonance_report(study)


def _modes_and_step(params: dict[str, Any], dofs: str, gravity: bool):
    """(the modes about the rest shape, the gait's step frequency [Hz] or None, why there is
    none): the step frequency from the period-1 limit cycle, when there is one."""
    from ..analysis.modes import spine_modes

    note_compiling()
    result = spine_modes(params, dofs=dofs, gravity=gravity)
    step_f, why = None, None
    try:
        from ..analysis.gait import limit_cycle

        step_f = 1.0 / limit_cycle(params).step_period_s
    except ParameterError as err:
        why = str(err)
    return result, step_f, why


def _print_resonance(report: dict[str, Any], as_json: bool, plot) -> None:
    if as_json:
        print_json(report)
        return
    console = Console()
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


def _print_modes(result, step_f: float | None, why: str | None, as_json: bool, plot) -> None:
    import numpy as np

    d = result.to_dict(step_f)
    if why is not None:
        d["step_frequency_note"] = why
    if as_json:
        print_json(d)
        return
    console = Console()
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


def register(app: typer.Typer) -> None:
    app.command()(gait)
    app.command("continue")(continue_)
    app.command()(basin)
    app.command()(modes)

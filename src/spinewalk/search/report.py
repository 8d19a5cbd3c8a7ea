"""The report of a study (``spinewalk optimize --report DIR``, ``spinewalk study report``).

Figures are Optuna's own (``optuna.visualization.matplotlib``) drawn over the study's feasible
trials (a copy in memory: the graded penalties of failed designs would only stretch the axes;
the tables count them): the optimisation history, the slices, the parameter importances (PED-ANOVA,
``optuna.importance.get_param_importances``) and, for several objectives, the Pareto front. The
best design (each design of the front) is evaluated again from scratch in this process; its
values must equal the stored ones exactly (``best.json`` says whether they do), and its run is
drawn (the paper's Fig. 5/6 layout), its limit cycle found (``cycle.json``, the multipliers'
figure) and animated (a GIF).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .storage import quiet_optuna
from .study import Search, best_trials, resimulate

GIF_SECONDS = 3.0
GIF_FPS = 12.0
TABLE_ROWS = 10


@dataclass
class StudyReport:
    """What :func:`write_report` wrote, and whether the best designs re-simulated to their
    stored values."""

    out: Path
    markdown: Path
    files: list[Path] = field(default_factory=list)
    best: list[dict[str, Any]] = field(default_factory=list)
    reproduced: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "report": str(self.markdown),
                "files": [str(p) for p in self.files], "best": self.best,
                "reproduced": self.reproduced}


def _feasible_view(study):
    """An in-memory copy of the study holding its feasible complete trials."""
    import optuna
    from optuna.trial import TrialState

    view = optuna.create_study(directions=study.directions)
    view.add_trials([t for t in study.get_trials(states=(TrialState.COMPLETE,))
                     if t.user_attrs.get("spinewalk", {}).get("feasible")])
    return view


def _save(ax, path: Path, files: list[Path]) -> None:
    import matplotlib.pyplot as plt

    fig = ax.ravel()[0].figure if hasattr(ax, "ravel") else ax.figure
    fig.set_size_inches(max(6.4, fig.get_size_inches()[0]), 4.8)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    files.append(path)


def write_report(study, search: Search, out: str | Path, *, animate: bool = True) -> StudyReport:
    """Write report.md, its figures and the best designs' re-simulation into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import optuna
    from optuna.trial import TrialState
    from optuna.visualization import matplotlib as vis

    quiet_optuna()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = StudyReport(out, out / "report.md")
    names = [o.name for o in search.plan.objectives]
    view = _feasible_view(study)
    trials = view.get_trials(deepcopy=False)
    all_trials = study.get_trials(deepcopy=False)
    counts = {s.name.lower(): sum(t.state == s for t in all_trials) for s in TrialState}
    lines = [f"# Study '{study.study_name}'", "",
             f"Objectives: {', '.join(o.spec() for o in search.plan.objectives)}; constraints: "
             f"{', '.join(c.spec() for c in search.plan.constraints) or 'none'}.", "",
             "Search space: " + ", ".join(f"`{d.spec()}`" for d in search.space)
             + "; fixed: " + (", ".join(f"{k} = {v}" for k, v in search.base.items())
                              or "the defaults of docs/model.md") + ".", "",
             f"Trials: {counts['complete']} complete ({len(trials)} feasible), "
             f"{counts['fail']} failed (errors, or a dead process's, retried), "
             f"{counts['running']} running, {counts['waiting']} waiting.", "",
             "The figures show the feasible trials only, numbered in order from 0 (the graded "
             "penalties of the others would only stretch the axes); the tables give the "
             "study's trial numbers.", ""]
    best = best_trials(study, search)
    lines += _best_table(study, search, best), ""
    if len(trials) >= 2:
        targets = [(i, n) for i, n in enumerate(names)]
        for i, name in targets:
            target = (lambda t, i=i: t.values[i]) if len(names) > 1 else None
            suffix = f"_{name}" if len(names) > 1 else ""
            _save(vis.plot_optimization_history(view, target=target, target_name=name),
                  out / f"history{suffix}.png", report.files)
            _save(vis.plot_slice(view, target=target, target_name=name),
                  out / f"slice{suffix}.png", report.files)
            if len(search.space) > 1 and len(trials) >= 4:
                try:
                    # PED-ANOVA (Optuna's default; fANOVA would need scikit-learn) ranks
                    # what makes the target low: a maximised objective is negated.
                    sign = -1.0 if search.plan.objectives[i].direction == "max" else 1.0
                    evaluator = optuna.importance.PedAnovaImportanceEvaluator()
                    importance = optuna.importance.get_param_importances(
                        view, evaluator=evaluator, target=lambda t, i=i, s=sign: s * t.values[i])
                    _save(vis.plot_param_importances(
                        view, evaluator=evaluator, target=lambda t, i=i, s=sign: s * t.values[i],
                        target_name=name), out / f"importance{suffix}.png", report.files)
                    lines.append(f"Parameter importances for {name} (PED-ANOVA): " + ", ".join(
                        f"{k} {v:.2f}" for k, v in importance.items()) + ".")
                    lines.append("")
                except (RuntimeError, ValueError) as err:
                    lines += [f"(no importances for {name}: {err})", ""]
        if len(names) > 1:
            _save(vis.plot_pareto_front(view, target_names=names), out / "pareto.png",
                  report.files)
    lines += _resimulate(search, best, out, report, animate)
    lines += ["## Files", ""] + [f"- [{p.name}]({p.name})" for p in report.files]
    report.markdown.write_text("\n".join(lines) + "\n")
    report.best = best
    return report


def _best_table(study, search: Search, best: list[dict[str, Any]]) -> str:
    names = [o.name for o in search.plan.objectives]
    pnames = [d.name for d in search.space]
    head = "## Best trials" if len(names) == 1 else "## Pareto front (feasible trials)"
    rows = [head, "", "| trial | " + " | ".join(names + pnames) + " |",
            "| --- |" + " --- |" * (len(names) + len(pnames))]
    if len(names) == 1:
        from optuna.trial import TrialState

        sign = 1 if search.plan.objectives[0].direction == "max" else -1
        done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.user_attrs.get("spinewalk", {}).get("feasible")]
        done.sort(key=lambda t: -sign * t.values[0])
        entries = [{"number": t.number, "params": t.params, "values": t.values}
                   for t in done[:TABLE_ROWS]]
    else:
        entries = best
    for e in entries:
        cells = [f"{v:.6g}" for v in e["values"]] + [
            f"{e['params'][p]:.6g}" if isinstance(e["params"][p], float) else str(e["params"][p])
            for p in pnames]
        rows.append(f"| {e['number']} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _resimulate(search: Search, best: list[dict[str, Any]], out: Path, report: StudyReport,
                animate: bool) -> list[str]:
    """Evaluate the best designs again; draw, analyse and animate the first."""
    from ..analysis.cycles import limit_cycle
    from ..analysis.section import GaitError
    from ..model.params import make_config
    from ..plots.figures import multipliers_figure
    from ..plots.trajectory import trajectory_figure
    from ..simulate import simulate

    if not best:
        return ["No feasible design: nothing to re-simulate.", ""]
    checks = []
    for entry in best:
        again = resimulate(search, entry["params"])
        same = again["values"] == entry["values"]
        checks.append({"number": entry["number"], "params": entry["params"],
                       "stored": entry["values"], "resimulated": again["values"],
                       "identical": same})
        report.reproduced &= same
    path = out / "best.json"
    path.write_text(json.dumps(checks, indent=2) + "\n")
    report.files.append(path)
    first = best[0]
    config = make_config(**search.base, **first["params"])
    if config.run.output_rate == 0:  # the figures need a time series (no measure changes)
        config = config.replace(output_rate=200.0)
    traj = simulate(config)
    figure = out / "best_run.png"
    trajectory_figure(traj, figure)
    report.files.append(figure)
    lines = ["## The best design, re-simulated from scratch", "",
             f"Trial {first['number']}: "
             + ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                         for k, v in first["params"].items()) + ".", "",
             f"Stored {first['values']}, re-simulated {checks[0]['resimulated']}: "
             + ("identical" if checks[0]["identical"] else "DIFFERENT") + f" ({len(checks)} "
             f"design(s) checked, {'all' if report.reproduced else 'not all'} identical; "
             f"[best.json](best.json)).", "", "![the best run](best_run.png)", ""]
    try:
        cycle = limit_cycle(config.on_plain_slope())  # rough ground has no cycle
        (out / "cycle.json").write_text(json.dumps(_plain(cycle.to_dict()), indent=2) + "\n")
        multipliers_figure(cycle, out / "best_multipliers.png")
        report.files += [out / "cycle.json", out / "best_multipliers.png"]
        ground = " on the plain slope" if config.terrain.rough else ""
        lines += [f"Its period-1 limit cycle{ground}: spectral radius {cycle.spectral_radius:.6g} "
                  f"({'stable' if cycle.stable else 'unstable'}), speed "
                  f"{cycle.speed_mps:.6g} m/s ([cycle.json](cycle.json)).", "",
                  "![multipliers](best_multipliers.png)", ""]
    except GaitError as err:
        lines += [f"No period-1 limit cycle found: {err}", ""]
    if animate:
        from ..plots.animation import animate as make_gif

        gif = out / "best.gif"
        make_gif(traj, gif, seconds=min(GIF_SECONDS, traj.t_final), fps=GIF_FPS)
        report.files.append(gif)
        lines += ["![the best design walking](best.gif)", ""]
    return lines


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


__all__ = ["StudyReport", "write_report"]

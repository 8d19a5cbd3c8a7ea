"""report.md: the figures, the paper's claims against our numbers, every parameter, the timings.

:func:`write_report` writes what :func:`spinewalk.studies.reproduce.reproduce` made (a
:class:`~.paper.Reproduction`) as Markdown next to its figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .._version import __version__
from ..model.params import SECTIONS, make_config
from ..simulate import Trajectory
from .agreement import FEATURES, agreement_score
from .claims import VERDICT_RULES
from .paper import FIG8_K, PAPER_BEST, Plan, Reproduction, pct
from .sweep import outcome_counts


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _parameter_table(params: dict[str, Any]) -> list[str]:
    flat = make_config(**params).flat()
    rows = ["| parameter | value | meaning |", "| --- | --- | --- |"]
    for _section, model in SECTIONS.items():
        for name, info in model.model_fields.items():
            value = flat[name]
            shown = f"{value:.6g}" if isinstance(value, float) else str(value)
            rows.append(f"| `{name}` | {shown} | {_md(info.description or '')} |")
    return rows


def _trace_line(name: str, traj: Trajectory) -> str:
    s, c = traj.summary(), traj.config.spine
    head = f"{name} (alpha = {c.alpha:g} deg, kappa = {pct(c.kappa)}): {s['outcome']}"
    if s["speed_mps"] is None:
        return head + f" ({s['cause']} at t = {s['t_end_s']:.3f} s)"
    return (head + f", speed {s['speed_mps']:.4f} m/s, step period {s['step_period_s']:.4f} s, "
            f"gait period {s['gait_period'] or 'none'}, phase lag {s['phase_lag']:.3f}, "
            f"smallest normal force {s['min_normal_force_N']:.3f} N, energy residual "
            f"{s['energy_residual_rel']:.1e}")


def _agreement_lines(features: dict[str, float]) -> list[str]:
    """The graded Fig. 4 agreement (studies/agreement.py): one row per feature and the score."""
    if not features:
        return []
    return ["**Graded agreement with Fig. 4** (`spinewalk/studies/agreement.py`, what a "
            "calibration climbs; each feature 0..1): "
            + ", ".join(f"{name.replace('_', ' ')} {value:.2f}" for name, value in features.items())
            + f"; score **{agreement_score(features):.2f} / {len(FEATURES)}**.", ""]


def _reading(params: dict[str, Any]) -> str:
    """The parameters that differ from docs/model.md's defaults, in words."""
    return ("docs/model.md's defaults except " + ", ".join(f"{k} = {v}" for k, v in params.items())
            + " (the rest: Table I of the paper and docs/model.md's choices for what it omits)")


def write_report(path: Path, rep: Reproduction, plan: Plan, files: dict[str, Path],
                 traces: dict[str, Trajectory]) -> Path:
    """report.md: how the model reads the paper, its claims against the model, the figures with
    what each shows, the traces behind them, every parameter and the timings (a section each,
    in the page's order)."""
    rel = {k: p.name for k, p in files.items()}
    lines = [*_intro_lines(rep, plan), *_claim_lines(rep), *_run_lines(rep, plan, rel, traces),
             *_fig8_lines(rep, plan, rel), *_table_lines(rep)]
    path.write_text("\n".join(lines))
    return path


def _intro_lines(rep: Reproduction, plan: Plan) -> list[str]:
    lines = [
        "# The paper's results, reproduced with spinewalk",
        "",
        f"Made by `{rep.command}` (spinewalk {__version__}) with "
        + (_reading(rep.params) if rep.params else
           "docs/model.md's defaults: Table I of the paper plus docs/model.md's choices for what "
           "it omits (N = 8 legs, m_l = 0.5 kg, a uniform rod, a = 0, natural lengths = the rest "
           "shape, linear cables)")
        + ". Those choices change the results: the paper's figures cannot be matched number for "
        "number, and this report says where our model agrees with the paper's claims and where "
        "it does not.",
        "",
    ]
    if plan.quick:
        lines += ["**This is the `--quick` version: a coarse grid, so the verdicts are only "
                  "indicative. Run `spinewalk reproduce` for the full study.**", ""]
    return lines


def _claim_lines(rep: Reproduction) -> list[str]:
    return [
        "## The paper's claims against this model", "",
        "| topic | the paper | this model | verdict |", "| --- | --- | --- | --- |",
        *[f"| {_md(c.topic)} | {_md(c.paper)} | {_md(c.ours)} | **{c.verdict}** |"
          for c in rep.claims],
        "",
        VERDICT_RULES,
        "",
        *_agreement_lines(rep.agreement),
    ]


def _run_lines(rep: Reproduction, plan: Plan, rel: dict[str, str],
               traces: dict[str, Trajectory]) -> list[str]:
    """Fig. 4 to 7 and the runs behind them."""
    f4 = rep.fig4
    counts = outcome_counts(f4)
    lines = [
        "## Fig. 4: walking speed over the spine's shape", "",
        f"alpha = {plan.alpha[0]:g}..{plan.alpha[-1]:g} deg ({len(plan.alpha)} values), "
        f"kappa = d/L = {', '.join(f'{k:.4g}' for k in plan.kappa)} ({len(plan.kappa)} values), "
        f"{f4['outcome'].size} runs of 40 s. Outcomes: "
        + ", ".join(f"{n} {k}" for k, n in counts.items()) + ".",
        "",
        f"![Fig. 4]({rel['fig4']})",
        "",
        "(a) surface, holes where the walker does not walk; (b) top view, blank cells do not walk; "
        "white squares: the paper's peaks, white triangle: the paper's valley, red star: our "
        "fastest cell, magenta diamond: our slowest walking cell; (c) the outcome of every cell "
        "with the guard that ended the run.",
        "",
        f"Fastest cell: **{rep.best['speed_mps']:.4f} m/s** at alpha = {rep.best['alpha']:g} "
        f"deg, kappa = {pct(rep.best['kappa'])}. Slowest walking cell: "
        f"**{rep.valley['speed_mps']:.4f} m/s** at alpha = {rep.valley['alpha']:g} deg, "
        f"kappa = {pct(rep.valley['kappa'])}.",
        "",
        "## Fig. 5: steady-state phase plane at the fastest cell", "",
        f"![Fig. 5]({rel['fig5']})", "",
        "## Fig. 6 and 7: the last 3 s at the fastest and the slowest walking cell", "",
        f"![Fig. 6]({rel['fig6']})", "", f"![Fig. 7]({rel['fig7']})", "",
    ]
    lines.append("The 40 s runs behind Fig. 5-7 and the claims:")
    lines.append("")
    for name, traj in traces.items():
        lines.append(f"- {_trace_line(name, traj)}")
    return lines


def _fig8_lines(rep: Reproduction, plan: Plan, rel: dict[str, str]) -> list[str]:
    """Fig. 8 and the animation."""
    f8 = rep.fig8
    return [
        "",
        "## Fig. 8: the leg/spine mass ratio", "",
        f"At the paper's best shape (alpha = {PAPER_BEST[0]:g} deg, kappa = "
        f"{pct(PAPER_BEST[1])}), leg (hub) mass m = {make_config(**rep.params).walker.m:g} kg "
        f"fixed, rod mass m_l = m / ratio with the rod's inertia following its mass (I_l = m_l L^2 / 12), "
        f"ratio m / m_l = {', '.join(f'{r:g}' for r in plan.ratios)}, k = "
        f"{', '.join(f'{k:g}' for k in FIG8_K)} N/m ({f8['outcome'].size} runs).",
        "",
        f"![Fig. 8]({rel['fig8']})", "",
        "## The walker at the fastest cell", "",
        f"![walker]({rel['gif']})", "",
        "Cables are coloured by tension (red pulls, blue pushes: docs/model.md's cables are linear).",
        "",
    ]


def _table_lines(rep: Reproduction) -> list[str]:
    """Every parameter used, the data and the timings."""
    return [
        "## Every parameter used", "",
        "All runs use these values except the swept ones (Fig. 4: alpha, kappa; Fig. 8: k, m_l "
        "at alpha = 150 deg, kappa = 80 %). Sweeps keep no time series (output_rate = 0); the "
        "traces of Fig. 5-7 and the animation are sampled at the default output rate.",
        "",
        *_parameter_table(rep.params),
        "",
        "## Data and timings", "",
        "The sweeps are Zarr stores in this directory (`spinewalk sweep --store PATH --export "
        "x.nc` exports one); rerunning the command resumes them.",
        "",
        *[f"- {k}: {v:.2f} s" for k, v in rep.timings.items()],
        "",
    ]


"""The study "does the spine make the walker robust?": how long designs survive rough ground,
measured by their Monte Carlo mean first-passage time (docs/model.md, "Stochastic stability";
docs/robustness.md shows the results and the command).

Three views, each a grid of :func:`.mfpt.mfpt_grid` (the same terrains for every design, so
the designs are compared on the same ground):

- MFPT against ``terrain_sigma`` for five spines: the paper's best design (the defaults), a
  stiff spine (k x 10), the softest k that still walks 40 s on the plain slope (found by
  bisection; k = 100 collapses at once), more damping (c x 4) and the paper's worst walking
  design (its valley, alpha = 120 deg, kappa = 0.6);
- the MFPT over the paper's Fig. 4 grid (alpha x kappa) at one sigma;
- the MFPT against k and against c at that sigma.

:func:`run_study` runs them into a directory (resumable stores, the figures, ``robustness.json``
with every number, and ``report.md`` stating the answer with its numbers).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model.params import ParameterError, make_config
from .mfpt import grid_points, mfpt_grid
from .mfpt_stats import holds_one

#: The paper's worst walking design (the valley of Fig. 4).
VALLEY = {"alpha": 120.0, "kappa": 0.6}
#: The softest k searched for (it must still walk on the plain slope), and the bisection's bracket.
K_SOFT_LOW = 100.0
K_SOFT_TOL = 5.0


@dataclass(frozen=True)
class Plan:
    """What one run of the study computes."""

    sigmas: tuple[float, ...]
    sigma_map: float  # the sigma of the Fig. 4 map and of the k and c curves
    alphas: tuple[float, ...]
    kappas: tuple[float, ...]
    ks: tuple[float, ...]
    cs: tuple[float, ...]
    runs: int
    max_steps: int


FULL = Plan(sigmas=(0.01, 0.02, 0.03, 0.04, 0.05, 0.06), sigma_map=0.04,
            alphas=tuple(float(a) for a in range(90, 180, 10)),
            kappas=tuple(i / 15 for i in range(2, 15, 2)),
            ks=(200.0, 300.0, 500.0, 1000.0, 2000.0, 5000.0), cs=(1.0, 2.5, 5.0, 10.0, 20.0),
            runs=40, max_steps=500)
QUICK = Plan(sigmas=(0.02, 0.04, 0.06), sigma_map=0.04, alphas=(120.0, 150.0),
             kappas=(0.6, 0.8), ks=(500.0, 5000.0), cs=(5.0, 20.0), runs=8, max_steps=100)


def softest_walking_k(base: Mapping[str, Any], k_high: float) -> float:
    """The smallest k (to K_SOFT_TOL N/m) at which ``base``'s walker still walks the whole run on
    the plain slope, by bisection over [K_SOFT_LOW, k_high] (assumes one threshold)."""
    from ..simulate import simulate

    def walks(k: float) -> bool:
        config = make_config(**{**base, "k": k, "output_rate": 0.0}).on_plain_slope()
        return simulate(config).outcome.value == "walking"

    if not walks(k_high):
        raise ParameterError(f"the design does not walk on the plain slope at k = {k_high:g} N/m")
    lo, hi = K_SOFT_LOW, k_high
    if walks(lo):
        return lo
    while hi - lo > K_SOFT_TOL:
        mid = (lo + hi) / 2
        if walks(mid):
            hi = mid
        else:
            lo = mid
    return hi


def designs(base: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The five spines of the sigma curves (module docstring), each as parameters over base."""
    config = make_config(**base)
    k, c = config.spine.k, config.spine.c
    soft = softest_walking_k(base, k)
    return {
        f"paper's best (k = {k:g}, c = {c:g})": {},
        f"stiff (k x 10 = {10 * k:g})": {"k": 10 * k},
        f"softest walking (k = {soft:g})": {"k": soft},
        f"more damping (c x 4 = {4 * c:g})": {"c": 4 * c},
        "paper's worst walking (alpha 120, kappa 0.6)": dict(VALLEY),
    }


def run_study(out: str | Path, base: Mapping[str, Any] | None = None, plan: Plan = FULL, *,
              workers: int | None = None, progress: bool = False,
              say: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Every view of the study into ``out`` (stores ``out/stores/*.zarr``, resumed when they
    exist; figures; ``robustness.json``; ``report.md``). Returns the numbers."""
    from ..plots.mfpt import mfpt_curves, mfpt_map

    out = Path(out)
    stores = out / "stores"
    stores.mkdir(parents=True, exist_ok=True)
    base = dict(base or {})
    say = say or (lambda text: None)
    common = {"runs": plan.runs, "max_steps": plan.max_steps, "workers": workers,
              "progress": progress}

    say("the five spines: MFPT against sigma")
    spines = designs(base)
    curves = {}
    for i, (label, params) in enumerate(spines.items()):
        curves[label] = mfpt_grid({"terrain_sigma": list(plan.sigmas)}, {**base, **params},
                                  store=stores / f"sigma_{i}.zarr", **common)
    mfpt_curves(curves, "terrain_sigma", out / "mfpt_vs_sigma.png",
                title=f"{plan.runs} runs per point, at most {plan.max_steps} front steps each",
                xlabel="terrain_sigma [m] (knots every terrain_dx = 0.1 m)")

    at = {**base, "terrain_sigma": plan.sigma_map}
    say(f"the Fig. 4 grid at sigma = {plan.sigma_map:g} m")
    fig4 = mfpt_grid({"alpha": list(plan.alphas), "kappa": list(plan.kappas)}, at,
                     store=stores / "fig4.zarr", **common)
    mfpt_map(fig4, out / "mfpt_map.png", title=f"MFPT at terrain_sigma = {plan.sigma_map:g} m",
             xlabel="kappa = d / L", ylabel="alpha [deg]")

    say(f"k and c at sigma = {plan.sigma_map:g} m")
    by_k = mfpt_grid({"k": list(plan.ks)}, at, store=stores / "k.zarr", **common)
    by_c = mfpt_grid({"c": list(plan.cs)}, at, store=stores / "c.zarr", **common)
    mfpt_curves({"k": by_k}, "k", out / "mfpt_vs_k.png", xlabel="k [N/m]",
                title=f"terrain_sigma = {plan.sigma_map:g} m, c = {make_config(**base).spine.c:g}")
    mfpt_curves({"c": by_c}, "c", out / "mfpt_vs_c.png", xlabel="c [N s/m]",
                title=f"terrain_sigma = {plan.sigma_map:g} m, k = {make_config(**base).spine.k:g}")

    numbers = {"plan": plan.__dict__, "base": base,
               "spines": {label: {"params": spines[label], "points": grid_points(ds)}
                          for label, ds in curves.items()},
               "fig4": grid_points(fig4), "k": grid_points(by_k), "c": grid_points(by_c)}
    (out / "robustness.json").write_text(json.dumps(numbers, indent=1, default=float) + "\n")
    (out / "report.md").write_text(report(numbers))
    return numbers


def _value(row: Mapping[str, Any]) -> str:
    if row["steps"] == 0:
        return "0 (every run fails before its first front step)"
    if row["mfpt_steps"] is None:
        return f"> {row['mfpt_lower']:.3g} (no failure)"
    return f"{row['mfpt_steps']:.3g} ({row['ci_low']:.3g} .. {row['ci_high']:.3g})"


def _estimate(row: Mapping[str, Any]) -> float:
    return row["mfpt_steps"] if row["mfpt_steps"] is not None else row["mfpt_lower"]


def _separated(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether a's 95 % interval lies wholly above b's (a censored a: its lower bound)."""
    a_low = a["ci_low"]
    b_high = b["ci_high"] if b["ci_high"] is not None else math.inf
    return a_low > b_high


def _sigmas(values: list[float]) -> str:
    """Sigmas as the report writes them: "0.02, 0.03 m"."""
    return ", ".join(f"{s:g}" for s in values) + " m"


def _verdict(better: list[float], worse: list[float]) -> str:
    if better and not worse:
        return f"survives longer than the paper's best at sigma = {_sigmas(better)}"
    if worse and not better:
        return f"survives less long than the paper's best at sigma = {_sigmas(worse)}"
    if better and worse:
        return (f"mixed: longer than the paper's best at sigma = {_sigmas(better)}, shorter at "
                f"{_sigmas(worse)}")
    return "not distinguishable from the paper's best at any sigma (the 95 % intervals overlap)"


def report(numbers: Mapping[str, Any]) -> str:
    """report.md: the answer in words, each claim with its numbers (95 % intervals)."""
    plan = numbers["plan"]
    spines = numbers["spines"]
    labels = list(spines)
    sigmas = plan["sigmas"]
    lines = ["# Does the spine make the walker robust?", "",
             f"Monte Carlo MFPT in front steps: {plan['runs']} runs per point on the same "
             f"terrains (terrain_seed 0 .. {plan['runs'] - 1}), each capped at "
             f"{plan['max_steps']} front steps; the estimate with its exact 95 % interval, or "
             f"its lower bound where no run failed.", "",
             "## MFPT against sigma", "",
             "| spine | " + " | ".join(f"sigma = {s:g} m" for s in sigmas) + " |",
             "|---|" + "---|" * len(sigmas)]
    for label in labels:
        cells = [_value(r) for r in spines[label]["points"]]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## What it says", ""]
    best = spines[labels[0]]["points"]
    for label in labels[1:]:
        other = spines[label]["points"]
        better = [s for s, a, b in zip(sigmas, other, best) if _separated(a, b)]
        worse = [s for s, a, b in zip(sigmas, other, best) if _separated(b, a)]
        text = ", ".join(f"{a['mfpt_steps'] / b['mfpt_steps']:.2g}x"
                         if a["mfpt_steps"] and b["mfpt_steps"] else "n/a (a bound only)"
                         for a, b in zip(other, best))
        verdict = _verdict(better, worse)
        lines.append(f"- {label}: {verdict}; MFPT ratio to the best per sigma: {text}.")
    fig4 = numbers["fig4"]
    top = max(fig4, key=_estimate)
    low = min(fig4, key=_estimate)
    lines += ["", f"## Over the Fig. 4 grid at sigma = {plan['sigma_map']:g} m", "",
              f"Longest-lived: alpha = {top['alpha']:g} deg, kappa = {top['kappa']:.3g}: "
              f"{_value(top)}. Shortest-lived: alpha = {low['alpha']:g} deg, kappa = "
              f"{low['kappa']:.3g}: {_value(low)}.", "",
              f"## Against k and c at sigma = {plan['sigma_map']:g} m", ""]
    for name in ("k", "c"):
        cells = ", ".join(f"{name} = {r[name]:g}: {_value(r)}" for r in numbers[name])
        lines.append(f"- {cells}.")
    points = ([r for label in labels for r in spines[label]["points"]] + list(fig4)
              + list(numbers["k"]) + list(numbers["c"]))
    checked = [r for r in points if r.get("hazard_ratio") is not None]
    changed = [r for r in checked if not holds_one(r.get("hazard_ci_low"), r.get("hazard_ci_high"))]
    lines += ["", "## Are the failures memoryless?", "",
              f"Of the {len(points)} points, {len(checked)} have 10 failures or more, enough to "
              f"compare the chance of failing per step in the two halves of their simulated steps "
              f"(docs/how-to/rough-ground.md); at {len(changed)} of them it differs at 95 %, and "
              f"their S / F depends on the cap of {plan['max_steps']} steps."]
    lines.append("")
    return "\n".join(lines)


__all__ = ["FULL", "K_SOFT_LOW", "K_SOFT_TOL", "QUICK", "VALLEY", "Plan", "designs", "report",
           "run_study", "softest_walking_k"]

"""The figures and numbers of docs/how-to/control.md: the closed loop's multipliers against the open
loop's, and the mean first-passage time on rough ground with and without feedback.

    .venv/bin/python bench/control_figures.py [--out docs/control] [--runs 40] [--max-steps 100]

1. Multipliers (``multipliers.png``, ``multipliers.json``): an open-loop-unstable period-1 gait
   at k = 1000 N/m, phi = 0.05 (where the passive cycle is unstable, docs/gait.md) with two
   small strokes (A_bottom = A_top = 1 mm, phase controller) under the discrete LQR law on
   A_bottom and A_top; the ``level-walker`` preset under the speed law on A_bottom (gain 0.01 m
   per m/s, target 0.70 m/s) and under the LQR law on its four strokes. Each closed loop's
   multipliers (its Jacobian on (z, m[, tau])) against the open loop's at the same strokes.
2. MFPT (``mfpt_feedback.png``, ``mfpt_feedback.json``): the ``level-walker`` on random rough
   ground (terrain_sigma on a grid, seeds 0 .. runs - 1, each run capped at --max-steps front
   steps), open loop and under the LQR law on its four strokes (bounded at half their nominal
   amplitudes), the same terrains for both; MFPT = S / F with its exact Poisson 95 % interval
   (docs/robustness.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import spinewalk as sw  # noqa: E402
from spinewalk.analysis.cycles import limit_cycle  # noqa: E402
from spinewalk.analysis.mfpt_stats import mfpt_estimate  # noqa: E402
from spinewalk.control.laws import FeedbackLaw, run_feedback, speed_law  # noqa: E402
from spinewalk.control.linear import closed_loop, lqr_law  # noqa: E402

UNSTABLE = dict(k=1000, phi=0.05, controller="phase", A_bottom=1e-3, A_top=1e-3, t_ramp=0.0)
CABLES = ("A_top", "A_front", "A_bottom", "A_rear")
SIGMAS = (0.002, 0.004, 0.006, 0.008, 0.010)


def _mu(values) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in values]


def multipliers(out: Path) -> dict:
    cases = {}
    cfg = sw.make_config(**UNSTABLE)
    cycle = limit_cycle(cfg)
    law, _ = lqr_law(cfg, cycle, ["A_bottom", "A_top"])
    cases["unstable gait, LQR on A_bottom, A_top"] = (cfg, closed_loop(cfg, law, cycle))
    level = sw.preset("level-walker")
    lcycle = limit_cycle(level)
    cases["level-walker, speed law on A_bottom"] = (level, closed_loop(
        level, speed_law("A_bottom", 0.01, 0.70), lcycle))
    llaw, _ = lqr_law(level, lcycle, CABLES)
    cases["level-walker, LQR on its 4 strokes"] = (level, closed_loop(level, llaw, lcycle))
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 4.2))
    record = {}
    circle = np.linspace(0, 2 * np.pi, 400)
    for ax, (name, (config, cl)) in zip(axes, cases.items()):
        ax.plot(np.cos(circle), np.sin(circle), color="0.6", lw=0.8)
        ax.scatter(cl.open_loop_multipliers.real, cl.open_loop_multipliers.imag, marker="o",
                   facecolors="none", edgecolors="C3", s=50,
                   label=f"open loop, |mu| max {cl.open_loop_spectral_radius:.3f}")
        ax.scatter(cl.multipliers.real, cl.multipliers.imag, marker="x", color="C0", s=40,
                   label=f"closed loop, |mu| max {cl.spectral_radius:.3f}")
        ax.set_aspect("equal")
        lim = max(1.1, 1.05 * float(np.abs(cl.open_loop_multipliers).max()))
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("Re mu")
        ax.set_ylabel("Im mu")
        ax.legend(fontsize=7, loc="lower left")
        record[name] = {"open_loop": _mu(cl.open_loop_multipliers),
                        "closed_loop": _mu(cl.multipliers),
                        "open_loop_spectral_radius": cl.open_loop_spectral_radius,
                        "closed_loop_spectral_radius": cl.spectral_radius,
                        "cycle_speed_mps": config.walker.step_length / cl.tau_s}
    fig.tight_layout()
    fig.savefig(out / "multipliers.png", dpi=110)
    plt.close(fig)
    return record


def mfpt_feedback(out: Path, runs: int, max_steps: int) -> dict:
    level = sw.preset("level-walker")
    cycle = limit_cycle(level)
    bound = 0.5 * np.abs(np.array(level.actuation.amplitudes))
    law, _ = lqr_law(level, cycle, CABLES, bound=bound)
    zero = FeedbackLaw(CABLES, np.zeros((4, 7)), np.zeros((4, 4)), np.zeros(4))
    t_end = 2.0 * max_steps * cycle.cycle_time_s
    record = {"sigma_m": list(SIGMAS), "runs": runs, "max_steps": max_steps}
    for name, each in (("open loop", zero), ("LQR feedback", law)):
        rows = []
        for sigma in SIGMAS:
            steps = failures = 0
            for seed in range(runs):
                cfg = level.replace(terrain_sigma=sigma, terrain_seed=seed, t_end=t_end)
                traj = run_feedback(cfg, each, samples=False, max_front_steps=max_steps)
                steps += traj.n_steps(1)
                failures += traj.outcome is not sw.Outcome.WALKING
            est = mfpt_estimate(steps, failures)
            rows.append(est.to_dict())
            print(f"{name:14s} sigma {sigma:.3f} m: {steps} steps, {failures} failures, "
                  f"MFPT {est.mfpt_steps or est.mfpt_lower}")
        record[name] = rows
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, name in enumerate(("open loop", "LQR feedback")):
        rows = record[name]
        x = np.array(SIGMAS) * (1 + 0.02 * (k - 0.5))
        for xi, row in zip(x, rows):
            lo, hi = row["ci95"]
            value = row["mfpt_steps"] if row["mfpt_steps"] is not None else row["mfpt_lower"]
            marker = "o" if row["mfpt_steps"] is not None else "^"
            top = hi if hi is not None else value
            ax.errorbar([xi], [value], yerr=[[value - lo], [top - value]], fmt=marker,
                        color=f"C{k}", capsize=3)
        ax.plot(x, [r["mfpt_steps"] or r["mfpt_lower"] for r in rows], color=f"C{k}", label=name)
    ax.set_yscale("log")
    ax.set_xlabel("terrain_sigma [m]")
    ax.set_ylabel("MFPT [front steps]")
    ax.set_title(f"level-walker on rough ground, {runs} terrains, cap {max_steps} steps "
                 f"(triangles: lower bounds, no failure)", fontsize=8)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "mfpt_feedback.png", dpi=110)
    plt.close(fig)
    return record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs/control")
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--max-steps", type=int, default=100)
    ap.add_argument("--skip-mfpt", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = multipliers(out)
    (out / "multipliers.json").write_text(json.dumps(record, indent=2) + "\n")
    for name, r in record.items():
        print(f"{name}: open loop {r['open_loop_spectral_radius']:.4f}, closed loop "
              f"{r['closed_loop_spectral_radius']:.4f}")
    if not args.skip_mfpt:
        m = mfpt_feedback(out, args.runs, args.max_steps)
        (out / "mfpt_feedback.json").write_text(json.dumps(m, indent=2) + "\n")


if __name__ == "__main__":
    main()

"""Benchmarks and studies of the gait analysis (spinewalk.gait, .modes, .basins).

    .venv/bin/python bench/bench_gait.py [--repeat 20] [--json FILE]       # timings
    .venv/bin/python bench/bench_gait.py --study [--figures DIR] [--json FILE]
    .venv/bin/python bench/bench_gait.py --jacobians [--repeat 20]    # only the Jacobian comparison

Timings (wall clock, numba cache warm, median of the repeats):
- ``limit_cycle()`` of the default walker with its Floquet multipliers (simulated 40 s guess,
  Newton, Jacobians at steps h and 2h), and from a guess 1e-2 off (Newton iterations shown);
- one evaluation of the return map; the finite-difference Jacobian;
- the Jacobian of the map by the variational equations against central differences (time per
  Jacobian, digits of agreement) on the default cycle and a tension-only cycle;
- a 40-point continuation with a period doubling and a fold (k = 1000, phi from 0.05 down);
- a basin start (one 40 s run and its classification);
- the spine modes of one walker.

``--study`` adds the resonance study: the alpha x kappa sweep (spinewalk.studies.sweep.run_sweep) with the
wheel+spine and spine-only modes at every point, the resonance report, and two controlled lines
continued with spinewalk.gait (cable stiffness k and the leg/spine mass ratio at the paper's best
shape), where the shape is fixed and only the spine's frequency moves. ``--figures DIR`` writes
the bifurcation diagram, the basin picture and the resonance figure there.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import spinewalk as sw
from spinewalk.analysis import basins, gait, modes


def timed(fn, repeat: int):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), result


def timings(repeat: int) -> dict:
    t_cold0 = time.perf_counter()
    gait.limit_cycle()
    cold = time.perf_counter() - t_cold0
    t_lc, t_lc_min, cycle = timed(gait.limit_cycle, repeat)
    z0 = cycle.fixed_point + 1e-2 * np.array([-1, -1, 1, 1, -1, 1, 1.0])
    t_far, _, far = timed(lambda: gait.limit_cycle(guess=(z0, cycle.gap_m)), repeat)
    rmap = gait.ReturnMap(cycle.config, cycle.gap_m)
    t_map, _, _ = timed(lambda: rmap(cycle.fixed_point), 20 * repeat)
    t_jac, _, _ = timed(lambda: gait.map_jacobian(rmap, cycle.fixed_point), repeat)
    t_guess, _, _ = timed(lambda: gait.simulated_guess(cycle.config), repeat)
    start = gait.limit_cycle(k=1000, phi=0.05)
    t_cont, _, branch = timed(lambda: gait.continuation(start, "phi", 0.046, max_points=40),
                              max(1, repeat // 10))
    t_basin, _, _ = timed(lambda: basins._run_start(
        sw.make_config(output_rate=0), {"dtheta_r": 2.0, "dtheta_f": 2.0}, basins.PERIOD_TOL),
        repeat)
    t_modes, _, _ = timed(modes.spine_modes, repeat)
    fd = []
    for h in (1e-3, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 1e-7):
        J, J2 = gait.map_jacobian(rmap, cycle.fixed_point, h), \
            gait.map_jacobian(rmap, cycle.fixed_point, 2 * h)
        mu, mu2 = np.linalg.eigvals(J), np.linalg.eigvals(J2)
        fd.append({"h": h, "jacobian_change": float(np.max(np.abs(J - J2))),
                   "multiplier_change": float(np.max(gait.match_eigenvalues(mu, mu2))),
                   "spectral_radius": float(np.max(np.abs(mu)))})
    return {
        "jacobians": jacobian_comparison(repeat),
        "fd_step_study": fd,
        "rimless_limit": rimless_limit(),
        "limit_cycle_default_s": t_lc,
        "limit_cycle_default_min_s": t_lc_min,
        "limit_cycle_first_call_in_process_s": cold,
        "limit_cycle_far_guess_s": t_far,
        "far_guess_newton_residuals": list(far.newton_residuals),
        "map_evaluation_s": t_map,
        "jacobian_s": t_jac,
        "guess_simulation_s": t_guess,
        "map_evaluations_per_limit_cycle": cycle.n_map_evaluations,
        "continuation_40_points_s": t_cont,
        "continuation_map_evaluations": branch.n_map_evaluations,
        "continuation_bifurcations": [(b.kind, b.value) for b in branch.bifurcations],
        "basin_start_s": t_basin,
        "spine_modes_s": t_modes,
        "default_cycle": cycle.to_dict(),
        "load_average": os.getloadavg()[0],
    }


TENSION_ONLY = dict(cable="tension_only", alpha=90, kappa=0.65, k=500)


def jacobian_comparison(repeat: int) -> dict:
    """Variational vs central-difference Jacobian of P at two cycles: ms per Jacobian and the
    number of digits they agree to, -log10(max abs(J_var - J_fd) / max abs(J_var)), beside the
    FD's own error estimate (h / 2h) and the variational one (tolerances 100x tighter)."""
    out = {}
    for name, params in (("default", {}), ("tension_only", TENSION_ONLY)):
        cycle = gait.limit_cycle(**params)
        rmap = gait.ReturnMap(cycle.config, cycle.gap_m)
        z = cycle.fixed_point
        t_var, _, (_, J) = timed(lambda rmap=rmap, z=z: rmap.linearize(z), repeat)
        _, Jt = rmap.linearize(z, gait.TIGHTER)
        t_fd, _, Jf = timed(lambda rmap=rmap, z=z: gait.map_jacobian(rmap, z), repeat)
        Jf2 = gait.map_jacobian(rmap, z, 2 * gait.FD_STEP)
        scale = float(np.max(np.abs(J)))
        mu, mu_f = np.linalg.eigvals(J), np.linalg.eigvals(Jf)
        out[name] = {
            "params": params,
            "variational_ms": t_var * 1e3,
            "fd_ms": t_fd * 1e3,
            "fd_with_error_estimate_ms": 2 * t_fd * 1e3,
            "max_abs_J": scale,
            "var_minus_fd": float(np.max(np.abs(J - Jf))),
            "digits_var_fd": float(-np.log10(np.max(np.abs(J - Jf)) / scale)),
            "fd_error_estimate": float(np.max(np.abs(Jf - Jf2))),
            "var_error_estimate": float(np.max(np.abs(J - Jt))),
            "multipliers_var_minus_fd": float(np.max(gait.match_eigenvalues(mu, mu_f))),
            "spectral_radius_var": float(np.max(np.abs(mu))),
            "spectral_radius_fd": float(np.max(np.abs(mu_f))),
        }
    return out


def print_jacobians(jc: dict) -> None:
    for name, r in jc.items():
        print(f"Jacobian at the {name} cycle: variational {r['variational_ms']:.2f} ms, central "
              f"differences {r['fd_ms']:.2f} ms ({r['fd_with_error_estimate_ms']:.2f} ms with the "
              f"2h check); agree to {r['digits_var_fd']:.1f} digits (max abs diff "
              f"{r['var_minus_fd']:.1e}; FD error estimate {r['fd_error_estimate']:.1e}, "
              f"variational {r['var_error_estimate']:.1e}); multipliers differ by "
              f"{r['multipliers_var_minus_fd']:.1e}; spectral radius {r['spectral_radius_var']:.10f}"
              f" (FD {r['spectral_radius_fd']:.10f})")


def rimless_limit() -> dict:
    """l_c = 0, k = c = 0: two plain rimless wheels; the multiplier eps^2 and the post-impact
    rate eps * w_minus of docs/model.md's closed form against limit_cycle()."""
    import math

    config = sw.make_config(l_c=0.0, k=0.0, c=0.0)
    w = config.walker
    M = w.m + w.m_l
    eps = (M * w.R ** 2 * math.cos(2 * w.alpha0) + w.I) / (M * w.R ** 2 + w.I)
    dE = 2 * M * w.g * w.R * math.sin(w.alpha0) * math.sin(w.phi)
    rate = eps * math.sqrt(2 * dE / (1 - eps ** 2) / (M * w.R ** 2 + w.I))
    start = sw.rest_state(config)
    q = start.q.copy()
    q[6] = -0.1  # the wheels out of phase
    c = gait.limit_cycle(config, guess=sw.State(q, start.qdot))
    mu = np.sort(c.multipliers[~c.neutral].real)
    return {"eps2": eps ** 2, "multipliers": mu.tolist(),
            "multiplier_error": float(np.max(np.abs(mu - eps ** 2))),
            "dtheta_f": c.fixed_point[5], "dtheta_f_closed_form": rate,
            "dtheta_f_error": abs(c.fixed_point[5] - rate), "n_neutral": int(c.neutral.sum())}


def controlled_line(param: str, to: float, max_points: int = 120) -> list[dict]:
    """Stable points of the default cycle continued in ``param``: speed, step frequency and the
    lowest wheel+spine mode's frequency at each (the shape stays the paper's best)."""
    branch = gait.continuation(None, param, to, max_points=max_points)
    rows = []
    for i, v in enumerate(branch.values):
        if not branch.stable[i]:
            continue
        config = gait.with_param(branch.config, param, v)
        m = modes.spine_modes(config)
        f1 = float(m.frequencies_hz[m.elastic][0])
        fs = 1.0 / float(branch.step_period_s[i])
        rows.append({param: float(v), "speed_mps": float(branch.speed_mps[i]),
                     "step_frequency_hz": fs, "mode_1_hz": f1, "ratio_1": f1 / fs})
    return rows


def study(figures: Path | None, workers: int | None) -> dict:
    alphas = np.arange(90.0, 170.01, 2.5)
    kappas = np.round(np.arange(0.3, 0.9501, 0.025), 6)
    t0 = time.perf_counter()
    res = modes.resonance_study(alphas, kappas, workers=workers)
    t_study = time.perf_counter() - t0
    report = modes.resonance_report(res)
    lines = {"k": controlled_line("k", 5000), "k_down": controlled_line("k", 300),
             "mass_ratio": controlled_line("mass_ratio", 3.0)}
    from scipy.stats import spearmanr

    for name, rows in lines.items():
        if len(rows) >= 3:
            s = [r["speed_mps"] for r in rows]
            report[f"line_{name}"] = {
                "n": len(rows),
                "range": [rows[0][name.split("_")[0] if name != "mass_ratio" else name],
                          rows[-1][name.split("_")[0] if name != "mass_ratio" else name]],
                "ratio_1_range": [min(r["ratio_1"] for r in rows),
                                  max(r["ratio_1"] for r in rows)],
                "speed_range": [min(s), max(s)],
                "spearman_speed_ratio_1": float(spearmanr(s, [r["ratio_1"] for r in rows])
                                                .statistic),
                "rows": rows,
            }
    speed = res["speed_mps"].values.ravel()
    lag = res["phase_lag"].values.ravel()
    lag = np.minimum(lag, 1 - lag)  # a lag near 1 is the rear landing just before the front
    ok = np.isfinite(speed) & np.isfinite(lag)
    plateau, fast = ok & (speed < 0.86), ok & (speed > 0.9)
    report["phase_lag"] = {"plateau_below_0.86_mps": {"n": int(plateau.sum()),
                                                      "median": float(np.median(lag[plateau]))},
                           "above_0.9_mps": {"n": int(fast.sum()),
                                             "median": float(np.median(lag[fast]))}}
    report["study_wall_s"] = t_study
    report["grid"] = {"alpha": [float(alphas[0]), float(alphas[-1]), 2.5],
                      "kappa": [float(kappas[0]), float(kappas[-1]), 0.025]}
    if figures is not None:
        from spinewalk.plots import figures as fig

        figures.mkdir(parents=True, exist_ok=True)
        fig.resonance_figure(res, figures / "gait_resonance.png")
        start = gait.limit_cycle(k=1000, phi=0.05)
        b1 = gait.continuation(start, "phi", 0.046, max_points=40)
        pd = next(b for b in b1.bifurcations if b.kind == "period_doubling")
        b2 = gait.switch_at_period_doubling(b1, pd, bounds=(0.046, 0.0505), max_points=40)
        lo = min(min(b1.values), min(b2.values))
        bf = gait.brute_force("phi", np.linspace(lo, 0.0505, 60), dict(k=1000),
                              start=b1.cycle(int(np.argmin(b1.values))), follow=True)
        fig.bifurcation_diagram([b1, b2], bf, "dtheta_f", path=figures / "gait_bifurcation.png")
        bas = basins.basin(dict(m_l=0.72), x=("dtheta_r", np.linspace(0.5, 4, 29)),
                           y=("dtheta_f", np.linspace(0.5, 4, 29)), workers=workers or 1)
        fig.basin_figure(bas, figures / "gait_basin.png")
        report["basin_fractions"] = bas.fractions()
        report["basin_wall_s"] = bas.elapsed_s
    return report


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--study", action="store_true", help="also run the resonance study")
    ap.add_argument("--figures", type=Path, default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--jacobians", action="store_true", help="only the Jacobian comparison")
    args = ap.parse_args()
    if args.jacobians:
        jc = jacobian_comparison(args.repeat)
        print_jacobians(jc)
        if args.json is not None:
            args.json.write_text(json.dumps(jc, indent=1, default=float))
        return
    out = {"timings": timings(args.repeat)}
    t = out["timings"]
    print(f"limit_cycle() default walker with multipliers: {t['limit_cycle_default_s'] * 1e3:.1f} "
          f"ms median (min {t['limit_cycle_default_min_s'] * 1e3:.1f} ms, first call in a process "
          f"{t['limit_cycle_first_call_in_process_s'] * 1e3:.0f} ms); "
          f"{t['map_evaluations_per_limit_cycle']} map evaluations")
    print(f"  guess simulation {t['guess_simulation_s'] * 1e3:.1f} ms, one map evaluation "
          f"{t['map_evaluation_s'] * 1e3:.3f} ms, Jacobian {t['jacobian_s'] * 1e3:.2f} ms")
    print(f"  from a guess 1e-2 off: {t['limit_cycle_far_guess_s'] * 1e3:.1f} ms, residuals "
          + ", ".join(f"{r:.2e}" for r in t["far_guess_newton_residuals"]))
    print(f"continuation, 40 points: {t['continuation_40_points_s']:.2f} s "
          f"({t['continuation_map_evaluations']} map evaluations), found "
          + ", ".join(f"{k} at {v:.6f}" for k, v in t["continuation_bifurcations"]))
    print(f"basin start: {t['basin_start_s'] * 1e3:.1f} ms; spine modes: "
          f"{t['spine_modes_s'] * 1e3:.2f} ms; load average {t['load_average']:.2f}")
    print_jacobians(t["jacobians"])
    for row in t["fd_step_study"]:
        print(f"  FD step h = {row['h']:.0e}: max|J(h)-J(2h)| = {row['jacobian_change']:.2e}, "
              f"multipliers change {row['multiplier_change']:.2e}")
    r = t["rimless_limit"]
    print(f"rimless-wheel limit: eps^2 = {r['eps2']:.12f}, multipliers "
          + ", ".join(f"{m:.12f}" for m in r["multipliers"])
          + f" (max error {r['multiplier_error']:.1e}); dtheta_f error {r['dtheta_f_error']:.1e};"
          f" {r['n_neutral']} neutral")
    d = t["default_cycle"]
    print("default cycle: " + json.dumps({k: d[k] for k in ("fixed_point", "speed_mps",
                                                         "step_period_s", "multipliers",
                                                         "multiplier_error", "stable")}))
    if args.study:
        out["study"] = study(args.figures, args.workers)
        s = out["study"]
        print(json.dumps({k: v for k, v in s.items() if not k.startswith("line_")}, indent=1,
                         default=float)[:6000])
        for key in [k for k in s if k.startswith("line_")]:
            print(key, json.dumps({k: v for k, v in s[key].items() if k != "rows"},
                                  default=float))
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    sys.exit(main())

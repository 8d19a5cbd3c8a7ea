"""Benchmarks and demonstrations of ``spinewalk optimize`` (docs/optimize.md).

    python bench/bench_optimize.py fig4       # 150 TPE trials vs random search vs the 252-cell grid
    python bench/bench_optimize.py design     # 5 parameters, fastest design with a stable cycle
    python bench/bench_optimize.py pareto     # speed vs spectral radius, NSGA-II, the front
    python bench/bench_optimize.py overhead   # trials vs the same runs in a sweep; Optuna's cost
    python bench/bench_optimize.py scaling    # 2 workers vs 1
    python bench/bench_optimize.py share      # Optuna's CPU per trial against the evaluation's

Each prints its numbers and writes one JSON line to ``--results`` (default
bench/optimize_results.jsonl); the figures go to docs/ (``--figures``). The studies live in
SQLite files under a temporary directory (``--keep DIR`` keeps them). Every number in
docs/optimize.md comes from these commands; the numba cache must be warm (the script warms it).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DOCS = HERE.parent / "docs"
FIG4_ALPHA = [float(a) for a in range(90, 180, 5)]
FIG4_KAPPA = [i / 15 for i in range(1, 15)]
FIG4_SPACE = ["alpha=90:175", "kappa=1/15:14/15"]
GRID_BEST = 1.0360  # the best of the 252 cells, m/s at 155 deg / 0.2 (docs/reproduction)


def warm() -> None:
    import spinewalk as sw
    from spinewalk.analysis.cycles import limit_cycle

    sw.simulate(t_end=0.1, output_rate=0).summary()
    limit_cycle()


def best_so_far(values: list[float]) -> list[float]:
    out, best = [], -float("inf")
    for v in values:
        best = max(best, v)
        out.append(best)
    return out


def speeds(study) -> list[float]:
    from optuna.trial import TrialState

    trials = sorted(study.get_trials(states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    return [t.values[0] for t in trials]


def fig4(args) -> dict:
    """150 TPE trials (several seeds) and 150 random ones on the Fig. 4 space, against the
    grid's 252 cells; the best TPE design re-simulated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import spinewalk as sw
    from spinewalk.search.study import resimulate
    from spinewalk.studies.sweep import best_point, run_sweep

    ds = run_sweep({"alpha": FIG4_ALPHA, "kappa": FIG4_KAPPA}, workers=args.workers)
    grid = best_point(ds, "speed_mps", "max")
    walking = ds["speed_mps"].where(ds["outcome"] == 0).values  # (alpha, kappa), sweep order
    grid_curve = best_so_far([v if v == v else -1.0 for v in walking.ravel()])
    out = {"grid_best": grid, "tpe": [], "random": []}
    curves: dict[str, list] = {}
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    ax.plot(range(1, len(grid_curve) + 1), grid_curve, color="0.4", lw=1.5,
            label=f"grid, 252 cells in sweep order (best {grid['speed_mps']:.4f})")
    for sampler in ("tpe", "random"):
        for seed in range(args.seeds):
            r = sw.optimize(FIG4_SPACE, ["speed_mps:max"], n_trials=args.trials, sampler=sampler,
                            seed=seed, storage=f"sqlite:///{args.dir}/fig4-{sampler}-{seed}.db",
                            workers=args.workers)
            best = r.best[0]
            again = resimulate(r.search, best["params"])
            row = {"seed": seed, "best": best["values"][0], "params": best["params"],
                   "resimulated": again["values"][0],
                   "identical": again["values"] == best["values"],
                   "trials_to_grid_best": next((i + 1 for i, v in enumerate(speeds(r.study))
                                                if v >= grid["speed_mps"]), None),
                   "wall_s": r.wall_time_s, "optuna_s": r.optuna_time_s}
            out[sampler].append(row)
            print(f"{sampler} seed {seed}: best {row['best']:.6f} m/s at alpha "
                  f"{best['params']['alpha']:.3f}, kappa {best['params']['kappa']:.4f}; "
                  f"re-simulated {row['resimulated']:.6f} "
                  f"({'identical' if row['identical'] else 'DIFFERENT'})"
                  f"; reaches the grid's best after {row['trials_to_grid_best']} trials; "
                  f"{row['wall_s']:.1f} s", flush=True)
            curves.setdefault(sampler, []).append(best_so_far(speeds(r.study)))
    import numpy as np

    for sampler, color in (("tpe", "C0"), ("random", "C1")):
        c = np.array(curves[sampler])
        x = np.arange(1, c.shape[1] + 1)
        name = "TPE" if sampler == "tpe" else "random search"
        ok = sum(row["best"] >= grid["speed_mps"] for row in out[sampler])
        ax.fill_between(x, c.min(axis=0), c.max(axis=0), color=color, alpha=0.15, lw=0)
        ax.plot(x, np.median(c, axis=0), color=color, lw=2,
                label=f"{name}: median of {len(c)} seeds, band min-max ({ok}/{len(c)} reach "
                      f"the grid's best)")
        ax.plot(x, c[0], color=color, lw=0.8, ls="--", label=f"{name}, seed 0")
    ax.axhline(grid["speed_mps"], color="0.4", ls=":", lw=1)
    ax.set_xlabel("runs (trials, or grid cells)")
    ax.set_ylabel("best walking speed so far [m/s]")
    top = max(row["best"] for rows in (out["tpe"], out["random"]) for row in rows)
    ax.set_ylim(0.85, top + 0.01)
    ax.set_xlim(0, 252)
    ax.set_title("Fig. 4 space (alpha 90-175 deg, kappa 1/15-14/15, defaults): convergence")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path = args.figures / "optimize_fig4.png"
    fig.savefig(path, dpi=120)
    print(f"written: {path}")
    return out


DESIGN_SPACE = ["alpha=90:175", "kappa=1/15:14/15", "k=50:2000:log", "c=0.5:20:log",
                "m_l=0.1:2:log"]


def design(args) -> dict:
    """The fastest design over 5 parameters whose limit cycle is stable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import spinewalk as sw
    from spinewalk.search.study import resimulate

    r = sw.optimize(DESIGN_SPACE, ["speed_mps:max"], constraints=["stable"],
                    n_trials=args.trials, seed=0, workers=args.workers,
                    storage=f"sqlite:///{args.dir}/design.db")
    best = r.best[0]
    again = resimulate(r.search, best["params"])
    row = {"best": best["values"][0], "params": best["params"],
           "spectral_radius": best["measures"]["spectral_radius"],
           "identical": again["values"] == best["values"], "n_feasible": r.n_feasible,
           "n_trials": r.n_trials, "wall_s": r.wall_time_s}
    print(f"design: best {row['best']:.6f} m/s, spectral radius {row['spectral_radius']:.4f}, "
          f"at {best['params']}; re-simulated identical: {row['identical']}; "
          f"{r.n_feasible}/{r.n_trials} feasible; {r.wall_time_s:.1f} s", flush=True)
    from optuna.trial import TrialState

    trials = sorted(r.study.get_trials(states=(TrialState.COMPLETE,)), key=lambda t: t.number)
    feas = [t.values[0] if t.user_attrs["spinewalk"]["feasible"] else float("nan")
            for t in trials]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    n = range(1, len(trials) + 1)
    axes[0].plot(n, feas, ".", color="C0", ms=4, label="stable designs")
    axes[0].plot(n, [t.values[0] if not t.user_attrs["spinewalk"]["feasible"] else float("nan")
                     for t in trials], "x", color="C3", ms=3,
                 label="penalised (fell, or unstable cycle)")
    axes[0].plot(n, best_so_far([v if v == v else -1 for v in feas]), color="k", lw=1.2,
                 label="best so far")
    axes[0].axhline(GRID_BEST, color="0.5", ls=":", lw=1, label="Fig. 4 grid's best")
    axes[0].set_xlabel("trial")
    axes[0].set_ylabel("speed_mps (penalty < 0) [m/s]")
    axes[0].set_ylim(-1.05, max(1.3, row["best"] + 0.1))
    axes[0].legend(fontsize=7, loc="lower right")
    axes[0].set_title("5-parameter TPE search, constraint: stable")
    cycle_traj = sw.simulate(**best["params"])
    ds = cycle_traj.timeseries
    t_end = float(ds["time"].values[-1])
    part = ds.sel(time=slice(t_end - 3, t_end))
    for wheel in ("front", "rear"):
        axes[1].plot(part["theta"].sel(wheel=wheel), part["dtheta"].sel(wheel=wheel), lw=0.8,
                     label=f"{wheel} wheel, last 3 s")
    axes[1].set_xlabel("theta [rad]")
    axes[1].set_ylabel("dtheta [rad/s]")
    p = best["params"]
    axes[1].set_title(f"best: alpha {p['alpha']:.1f}, kappa {p['kappa']:.3f}, k {p['k']:.0f}, "
                      f"c {p['c']:.2f}, m_l {p['m_l']:.3f}: {row['best']:.4f} m/s", fontsize=8)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    path = args.figures / "optimize_design.png"
    fig.savefig(path, dpi=120)
    print(f"written: {path}")
    return row


def pareto(args) -> dict:
    """Speed (max) against the spectral radius (min) over alpha, kappa and k: NSGA-II."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.trial import TrialState

    import spinewalk as sw

    space = ["alpha=90:175", "kappa=1/15:14/15", "k=50:2000:log"]
    r = sw.optimize(space, ["speed_mps:max", "spectral_radius:min"], n_trials=args.trials,
                    seed=0, workers=args.workers, storage=f"sqlite:///{args.dir}/pareto.db")
    trials = [t for t in r.study.get_trials(states=(TrialState.COMPLETE,))
              if t.user_attrs["spinewalk"]["feasible"]]
    front = r.best
    print(f"pareto: {len(front)} designs on the front of {len(trials)} feasible / {r.n_trials} "
          f"trials ({r.sampler}); {r.wall_time_s:.1f} s", flush=True)
    for e in front:
        print(f"  speed {e['values'][0]:.4f} m/s, radius {e['values'][1]:.4f} at {e['params']}")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.scatter([t.values[0] for t in trials], [t.values[1] for t in trials], s=8, color="0.6",
               label="walking designs")
    fx = sorted((e["values"][0], e["values"][1]) for e in front)
    ax.plot([p[0] for p in fx], [p[1] for p in fx], "o-", color="C3", ms=4,
            label=f"Pareto front ({len(front)} designs)")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="stability limit")
    ax.set_xlabel("speed_mps [m/s] (max)")
    ax.set_ylabel("spectral_radius (min)")
    ax.set_ylim(0, min(2.0, max(t.values[1] for t in trials) * 1.05))
    ax.set_title(f"speed vs spectral radius over alpha, kappa, k: NSGA-II, {r.n_trials} trials")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = args.figures / "optimize_pareto.png"
    fig.savefig(path, dpi=120)
    print(f"written: {path}")
    return {"front": front, "n_feasible": len(trials), "n_trials": r.n_trials,
            "wall_s": r.wall_time_s}


GRID_PARAMS = [f"alpha={','.join(f'{a:g}' for a in FIG4_ALPHA)}",
               "kappa=" + ",".join(repr(k) for k in FIG4_KAPPA)]


def overhead(args) -> dict:
    """The Fig. 4 grid's 252 runs as a sweep and as a study (grid sampler: the same runs),
    per storage and worker count, best of ``--repeat``; the evaluation alone; Optuna's cost."""
    import spinewalk as sw
    from spinewalk.model.params import make_config
    from spinewalk.search.objectives import Plan, evaluate, parse_objective
    from spinewalk.studies.sweep import run_block, run_sweep

    n = len(FIG4_ALPHA) * len(FIG4_KAPPA)
    points = [{"alpha": a, "kappa": k} for a in FIG4_ALPHA for k in FIG4_KAPPA]
    plan = Plan((parse_objective("speed_mps:max"),))

    cases = {"sweep_block_in_process": lambda: run_block({}, points, (n,)),
             "evaluate_in_process": lambda: [evaluate({}, p, plan) for p in points]}
    make_config()

    def study(storage: str, w: int, sampler: str = "grid"):
        tag = f"{time.perf_counter_ns()}"
        url = {"memory": None, "sqlite": f"sqlite:///{args.dir}/o-{tag}.db",
               "journal": f"journal:{args.dir}/o-{tag}.log"}[storage]
        params = GRID_PARAMS if sampler == "grid" else FIG4_SPACE
        r = sw.optimize(params, ["speed_mps:max"], n_trials=n, sampler=sampler, seed=0,
                        storage=url, workers=w)
        assert r.n_trials == n
        return r.optuna_time_s

    for w in (1, 2):
        cases[f"sweep_w{w}"] = lambda w=w: run_sweep({"alpha": FIG4_ALPHA, "kappa": FIG4_KAPPA},
                                                     workers=w)
        for storage in ("memory", "sqlite", "journal"):
            cases[f"grid_study_{storage}_w{w}"] = lambda s=storage, w=w: study(s, w)
    for sampler in ("tpe", "random"):
        for storage in ("memory", "sqlite"):
            cases[f"{sampler}_study_{storage}_w1"] = lambda s=storage, m=sampler: study(s, 1, m)
    # Interleaved repeats (the machine is shared: a slow spell hits every case alike), best of.
    # CPU time of this process too: with one worker it is all the work (the driver's and the
    # runs'), and far less sensitive than wall time to other programs on a shared machine.
    if args.only_w1:
        cases = {k: v for k, v in cases.items() if not k.endswith("w2")}
    walls: dict[str, list[float]] = {k: [] for k in cases}
    cpus: dict[str, list[float]] = {k: [] for k in cases}
    optuna_s: dict[str, float] = {}
    for _ in range(args.repeat):
        for key, fn in cases.items():
            t0, c0 = time.perf_counter(), time.process_time()
            extra = fn()
            walls[key].append(time.perf_counter() - t0)
            cpus[key].append(time.process_time() - c0)
            if isinstance(extra, float):
                optuna_s[key] = min(optuna_s.get(key, float("inf")), extra)
    rows = {k: (min(v), v, optuna_s[k]) if k in optuna_s else (min(v), v)
            for k, v in walls.items()}
    print(f"{'case':32s} {'CPU [s]':>9s} {'vs sweep':>9s}   (this process; w1: all the work)")
    for key in cases:
        ref = "sweep_block_in_process" if "process" in key else (
            "sweep_w2" if key.endswith("w2") else "sweep_w1")
        print(f"{key:32s} {min(cpus[key]):9.3f} {min(cpus[key]) / min(cpus[ref]):9.3f}")
    print(f"{'case':32s} {'wall [s]':>9s} {'per run [ms]':>13s} {'vs sweep':>9s} "
          f"{'optuna [ms/trial]':>18s}")
    for key, row in rows.items():
        wall = row[0]
        ref_key = "sweep_block_in_process" if "process" in key else (
            "sweep_w2" if key.endswith("w2") else "sweep_w1")
        ratio = wall / rows[ref_key][0]
        optuna_ms = f"{1000 * row[2] / n:18.2f}" if len(row) > 2 else " " * 18
        print(f"{key:32s} {wall:9.3f} {1000 * wall / n:13.2f} {ratio:9.3f} {optuna_ms}")
    return {k: {"wall_s": v[0], "walls_s": v[1], "cpu_s": min(cpus[k]), "cpus_s": cpus[k],
                **({"optuna_s": v[2]} if len(v) > 2 else {})} for k, v in rows.items()}


def scaling(args) -> dict:
    """The same trials (grid sampler over the Fig. 4 grid; and 40 spectral-radius trials) on 1
    and 2 workers."""
    import spinewalk as sw

    out = {}
    n = len(FIG4_ALPHA) * len(FIG4_KAPPA)
    sr_params = ["alpha=140,145,150,155,160", "kappa=0.4,0.5,0.6,0.7,0.8,0.9,0.933333,0.2"]
    for label, params, objectives, trials in (
            ("speed, 252 runs", GRID_PARAMS, ["speed_mps:max"], n),
            ("spectral_radius, 40 cycles", sr_params, ["spectral_radius:min"], 40)):
        for storage in ("memory", "sqlite"):
            walls = {}
            for w in (1, 2):
                best = float("inf")
                for rep in range(args.repeat):
                    url = None if storage == "memory" else \
                        f"sqlite:///{args.dir}/sc-{w}-{rep}-{time.perf_counter_ns()}.db"
                    r = sw.optimize(params, objectives, n_trials=trials, sampler="grid",
                                    storage=url, workers=w)
                    best = min(best, r.wall_time_s)
                walls[w] = best
            out[f"{label}, {storage}"] = {"w1_s": walls[1], "w2_s": walls[2],
                                          "speedup": walls[1] / walls[2]}
            print(f"{label:28s} {storage:7s} 1 worker {walls[1]:7.2f} s, 2 workers "
                  f"{walls[2]:7.2f} s: {walls[1] / walls[2]:.2f}x", flush=True)
    return out


def share(args) -> dict:
    """Optuna's share of a one-worker SQLite study's CPU, per objective: random trials on the
    Fig. 4 space (``--repeat`` studies of each), the driver's Optuna time per trial against the
    rest of the process's CPU (the evaluations) per trial."""
    import spinewalk as sw

    out = {}
    for objective, n in (("speed_mps:max", 252), ("spectral_radius:min", 60)):
        rows = []
        for rep in range(args.repeat):
            c0 = time.process_time()
            r = sw.optimize(FIG4_SPACE, [objective], n_trials=n, sampler="random", seed=rep,
                            storage=f"sqlite:///{args.dir}/share-{rep}-{objective[:5]}.db",
                            workers=1)
            evaluation = time.process_time() - c0 - r.optuna_time_s
            rows.append({"optuna_ms": r.optuna_time_s / n * 1e3,
                         "evaluation_ms": evaluation / n * 1e3,
                         "overhead": r.optuna_time_s / evaluation})
            print(f"{objective:22s} {n} trials: Optuna {rows[-1]['optuna_ms']:.1f} ms a trial, "
                  f"evaluation {rows[-1]['evaluation_ms']:.1f} ms, overhead "
                  f"{rows[-1]['overhead']:.0%}")
        out[objective] = rows
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=["fig4", "design", "pareto", "overhead", "scaling", "share"])
    parser.add_argument("--trials", type=int, default=None)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--workers", type=int, default=None,
                        help="default: 1 for fig4 (reproducible with --seed), 2 otherwise")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--figures", type=Path, default=DOCS)
    parser.add_argument("--results", type=Path, default=HERE / "optimize_results.jsonl")
    parser.add_argument("--keep", type=Path, default=None)
    parser.add_argument("--only-w1", action="store_true", help="overhead: one worker only")
    args = parser.parse_args()
    args.trials = args.trials or {"fig4": 150, "design": 200, "pareto": 200}.get(args.what, 0)
    args.workers = args.workers or (1 if args.what == "fig4" else 2)
    warm()
    with tempfile.TemporaryDirectory() as tmp:
        args.dir = args.keep or Path(tmp)
        args.dir.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        result = globals()[args.what](args)
    import os

    record = {"what": args.what, "trials": args.trials, "workers": args.workers,
              "load_average": os.getloadavg(), "wall_s": time.perf_counter() - t0,
              "result": result}
    with args.results.open("a") as f:
        f.write(json.dumps(record, default=str) + "\n")


if __name__ == "__main__":
    main()

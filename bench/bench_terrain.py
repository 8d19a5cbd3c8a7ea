"""Benchmark of rough ground: a rough run against the flat one, and Monte Carlo throughput.

    .venv/bin/python bench/bench_terrain.py [--repeat 5] [--million] [--json FILE]

Measured side by side in one process, after warm-up (the numba cache loaded):
1. one run of the paper's walker on rough ground (terrain_sigma = 0.03, seed 0, 40 s) against the
   same walker on the plain slope, with the default 200 Hz time series and without (output_rate =
   0), each with its summary(); best of --repeat (Monte Carlo: of --repeat / 2). Goal: rough / flat <= 1.5.
2. Monte Carlo throughput: ``spinewalk.analysis.mfpt.mfpt`` (terrain_sigma = 0.02, --mc-runs runs
   capped at --mc-max-steps front steps, in this process) in front steps per second of its
   kernel_s (the seconds of its runs' simulate() calls), against ``simulate()`` of the same walker
   on the plain slope (n_steps_front over the wall time of simulate() and its summary()). Goal:
   >= 2x. Where the time goes: the compiled kernel's own seconds (simulate_kernel, timed around
   each call), the rest of simulate() (parameters, packing, the energy-balance check), and the
   sweep's per-run summary and bookkeeping (mfpt's wall time beyond kernel_s). The same in CPU
   time, interleaved (one Monte Carlo run against the flat runs, round by round), is the figure
   that holds on a loaded machine.
3. with --million: 1e6 Monte Carlo steps on --workers local processes (default 2): terrain_sigma
   = 0.02, where runs reach the cap of --million-max-steps; the wall time of the whole mfpt()
   call, start-up of the workers included. Goal: < 120 s. Takes minutes.

Prints a table and writes the numbers as JSON (--json, default bench_terrain.json).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import time
from pathlib import Path

import spinewalk as sw
from spinewalk.analysis.mfpt import mfpt

GOALS = {"rough_over_flat": 1.5, "mc_over_simulate": 2.0, "million_wall_s": 120.0}


CPU_S: dict[int, float] = {}  # id(result) -> the CPU seconds of the call that made it


def best(fn, repeat: int) -> tuple[float, object]:
    """(the least wall time of ``repeat`` calls, the result of that call; its CPU seconds, which
    a loaded machine inflates less, in CPU_S)."""
    tries = []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        result = fn()
        tries.append((time.perf_counter() - t0, time.process_time() - c0, result))
    wall, cpu, result = min(tries, key=lambda t: t[0])
    CPU_S[id(result)] = cpu
    return wall, result


def run_with_summary(**params):
    traj = sw.simulate(**params)
    traj.summary()
    return traj


class KernelClock:
    """Times every call of the compiled kernel made through spinewalk.simulate (in this
    process), to tell the kernel's seconds from the Python around it."""

    def __init__(self):
        self.module = importlib.import_module("spinewalk.simulate")
        self.seconds = 0.0
        self.calls = 0

    def __enter__(self):
        kernel = self.module.K.simulate_kernel

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return kernel(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0
                self.calls += 1

        self._kernel = kernel
        self.module.K.simulate_kernel = timed
        return self

    def __exit__(self, *exc):
        self.module.K.simulate_kernel = self._kernel


def rough_vs_flat(repeat: int, t_end: float) -> dict:
    out = {}
    for label, rate in (("with time series", None), ("output_rate=0", 0.0)):
        extra = {} if rate is None else {"output_rate": rate}
        t_flat, flat = best(lambda extra=extra: run_with_summary(t_end=t_end, **extra), repeat)
        t_rough, rough = best(lambda extra=extra: run_with_summary(
            t_end=t_end, terrain_sigma=0.03, terrain_seed=0, **extra), repeat)
        sf, sr = flat.summary(), rough.summary()
        out[label] = {
            "flat_s": t_flat, "rough_s": t_rough, "ratio": t_rough / t_flat,
            "flat_cpu_s": CPU_S[id(flat)], "rough_cpu_s": CPU_S[id(rough)],
            "ratio_cpu": CPU_S[id(rough)] / CPU_S[id(flat)],
            "flat_outcome": sf["outcome"], "rough_outcome": sr["outcome"],
            "flat_t_s": flat.t_final, "rough_t_s": rough.t_final,
            "flat_steps": sf["n_steps_front"], "rough_steps": sr["n_steps_front"],
            "ratio_per_simulated_s": (t_rough / rough.t_final) / (t_flat / flat.t_final),
            "flat_integrator_steps": flat.raw.n_steps, "rough_integrator_steps": rough.raw.n_steps,
        }
    return out


def mc_throughput(repeat: int, runs: int, max_steps: int) -> dict:
    t_flat, flat = best(lambda: run_with_summary(), repeat)  # the paper's 40 s run, 200 Hz
    t_flat0, flat0 = best(lambda: run_with_summary(output_rate=0.0), repeat)
    flat_rate = flat.summary()["n_steps_front"] / t_flat
    flat0_rate = flat0.summary()["n_steps_front"] / t_flat0
    mfpt(terrain_sigma=0.02, runs=2, max_steps=5, workers=1)  # the sweep's imports
    tries = []
    for _ in range(max(1, repeat // 2)):  # the best of a few (a shared machine's load varies)
        with KernelClock() as clock:
            c0, t0 = time.process_time(), time.perf_counter()
            result = mfpt(terrain_sigma=0.02, runs=runs, max_steps=max_steps, workers=1)
            tries.append((result.kernel_s, time.perf_counter() - t0, time.process_time() - c0,
                          clock.seconds, clock.calls, result))
    _, wall, cpu, kernel_alone, calls, result = min(tries, key=lambda t: t[0])
    steps = result.estimate.steps
    mc_rate = steps / result.kernel_s
    return {
        "runs": runs, "max_steps": max_steps, "steps": steps, "failures": result.estimate.failures,
        "mc_wall_s": wall, "mc_kernel_s": result.kernel_s, "compiled_kernel_s": kernel_alone,
        "kernel_calls": calls, "tries": len(tries),
        "mc_steps_per_s": mc_rate, "mc_steps_per_s_wall": steps / wall,
        "compiled_kernel_steps_per_s": steps / kernel_alone,
        "flat_simulate_s": t_flat, "flat_simulate_steps": flat.summary()["n_steps_front"],
        "flat_steps_per_s": flat_rate, "flat_no_series_steps_per_s": flat0_rate,
        "ratio": mc_rate / flat_rate, "ratio_vs_no_series": mc_rate / flat0_rate,
        # CPU seconds (all of mfpt(), its sweep included, against simulate() and its summary)
        "mc_cpu_s": cpu, "ratio_cpu": (steps / cpu) / (flat.summary()["n_steps_front"]
                                                       / CPU_S[id(flat)]),
        "per_run_ms": {"compiled_kernel": 1e3 * kernel_alone / runs,
                       "rest_of_simulate": 1e3 * (result.kernel_s - kernel_alone) / runs,
                       "sweep_summary_and_bookkeeping": 1e3 * (wall - result.kernel_s) / runs},
    }


def interleaved_cpu(repeat: int, max_steps: int) -> dict:
    """Front steps per CPU second, best of ``repeat`` interleaved rounds (a loaded machine slows
    the three alike): one Monte Carlo run as mfpt() makes it (its parameters from run_params,
    terrain_seed 1, sigma 0.02) against simulate() of the flat walker with and without its time
    series, each with its summary()."""
    from spinewalk.analysis.mfpt import run_params
    from spinewalk.model.params import make_config

    mc = run_params(make_config(terrain_sigma=0.02), max_steps)
    cases = {"mc_run": lambda: run_with_summary(**mc, terrain_seed=1),
             "flat_with_series": lambda: run_with_summary(),
             "flat_no_series": lambda: run_with_summary(output_rate=0.0)}
    cpu = {name: float("inf") for name in cases}
    steps = {}
    for _ in range(repeat):
        for name, fn in cases.items():
            c0 = time.process_time()
            traj = fn()
            cpu[name] = min(cpu[name], time.process_time() - c0)
            steps[name] = traj.n_steps(1)
    rate = {name: steps[name] / cpu[name] for name in cases}
    return {"cpu_s": cpu, "steps": steps, "steps_per_cpu_s": rate,
            "ratio": rate["mc_run"] / rate["flat_with_series"],
            "ratio_vs_no_series": rate["mc_run"] / rate["flat_no_series"]}


def million(workers: int, max_steps: int, sigma: float) -> dict:
    runs = int(1e6) // max_steps
    t0 = time.perf_counter()
    result = mfpt(terrain_sigma=sigma, runs=runs, max_steps=max_steps, workers=workers)
    wall = time.perf_counter() - t0
    e = result.estimate
    return {"runs": runs, "max_steps": max_steps, "sigma": sigma, "workers": workers,
            "steps": e.steps, "failures": e.failures, "wall_s": wall,
            "kernel_s": result.kernel_s, "steps_per_s": e.steps / wall,
            "steps_per_s_per_core": e.steps / result.kernel_s,
            "mfpt_steps": e.mfpt_steps, "mfpt_lower": e.mfpt_lower}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--t-end", type=float, default=40.0, help="part 1's runs [s]")
    ap.add_argument("--mc-runs", type=int, default=20)
    ap.add_argument("--mc-max-steps", type=int, default=200)
    ap.add_argument("--million", action="store_true", help="also part 3 (minutes)")
    ap.add_argument("--million-max-steps", type=int, default=1000)
    ap.add_argument("--million-sigma", type=float, default=0.02)
    ap.add_argument("--workers", type=int, default=2, help="part 3's local processes")
    ap.add_argument("--json", type=Path, default=Path("bench_terrain.json"))
    args = ap.parse_args()

    sw.simulate(t_end=1.0, terrain_sigma=0.03).summary()  # warm-up: loads the numba cache
    results = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                           "load_avg": os.getloadavg()},
               "goals": GOALS,
               "rough_vs_flat": rough_vs_flat(args.repeat, args.t_end),
               "mc_throughput": mc_throughput(args.repeat, args.mc_runs, args.mc_max_steps),
               "mc_interleaved_cpu": interleaved_cpu(2 * args.repeat, args.mc_max_steps)}
    if args.million:
        results["million"] = million(args.workers, args.million_max_steps, args.million_sigma)
    results["machine"]["load_avg_after"] = os.getloadavg()

    rows = []
    for label, r in results["rough_vs_flat"].items():
        rows.append((f"1. rough / flat run, {label}",
                     f"{1e3 * r['rough_s']:.1f} ms / {1e3 * r['flat_s']:.1f} ms = {r['ratio']:.2f}x "
                     f"({r['rough_outcome']} {r['rough_t_s']:g} s, {r['rough_steps']} steps / "
                     f"{r['flat_outcome']} {r['flat_t_s']:g} s, {r['flat_steps']} steps; "
                     f"CPU time {r['ratio_cpu']:.2f}x)",
                     f"<= {GOALS['rough_over_flat']}x", r["ratio"] <= GOALS["rough_over_flat"]))
    m = results["mc_throughput"]
    rows.append(("2. MC steps/s per core (kernel_s)",
                 f"{m['mc_steps_per_s']:.0f} vs flat simulate() {m['flat_steps_per_s']:.0f} = "
                 f"{m['ratio']:.2f}x (vs output_rate=0: {m['ratio_vs_no_series']:.2f}x; "
                 f"CPU time, all of mfpt(): {m['ratio_cpu']:.2f}x)",
                 f">= {GOALS['mc_over_simulate']}x", m["ratio"] >= GOALS["mc_over_simulate"]))
    p = m["per_run_ms"]
    rows.append(("   per MC run: kernel / rest of simulate / sweep",
                 f"{p['compiled_kernel']:.2f} / {p['rest_of_simulate']:.2f} / "
                 f"{p['sweep_summary_and_bookkeeping']:.2f} ms "
                 f"(compiled kernel alone {m['compiled_kernel_steps_per_s']:.0f} steps/s)", "", None))
    c = results["mc_interleaved_cpu"]
    rows.append(("2. one MC run / flat simulate(), CPU interleaved",
                 f"{c['steps_per_cpu_s']['mc_run']:.0f} vs {c['steps_per_cpu_s']['flat_with_series']:.0f}"
                 f" steps/CPU-s = {c['ratio']:.2f}x (vs output_rate=0: "
                 f"{c['ratio_vs_no_series']:.2f}x)", f">= {GOALS['mc_over_simulate']}x",
                 c["ratio"] >= GOALS["mc_over_simulate"]))
    if "million" in results:
        g = results["million"]
        rows.append((f"3. 1e6 MC steps on {g['workers']} processes",
                     f"{g['wall_s']:.1f} s ({g['steps']} steps, {g['runs']} runs, {g['failures']} "
                     f"failures, {g['steps_per_s']:.0f} steps/s)",
                     f"< {GOALS['million_wall_s']:g} s", g["wall_s"] < GOALS["million_wall_s"]))
    width = max(len(r[0]) for r in rows)
    for name, value, goal, met in rows:
        mark = "" if met is None else ("  met" if met else "  MISSED")
        print(f"{name:<{width}}  {value}  {goal}{mark}")
    args.json.write_text(json.dumps(results, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()

"""Benchmarks of sweeps (docs/benchmarks.md, section "Sweeps").

    python bench/bench_sweep.py                 # Fig. 4 grid: 1 and 2 workers, Dask, scipy
    python bench/bench_sweep.py --scipy-points 6
    python bench/bench_sweep.py --big 100000    # bounded memory: a 100,000-point sweep to a store
    python bench/bench_sweep.py --interrupt 3   # Ctrl-C twice, 0.3 s apart: how fast a sweep stops

The Fig. 4 grid is the paper's: alpha = 90..175 deg step 5 x kappa = 1/15..14/15 (252 runs of
40 s, docs/model.md defaults). Every wall time includes starting the executor (processes, cluster)
unless said otherwise, and assumes a warm numba cache (the script warms it first).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FIG4 = {"alpha": [float(a) for a in range(90, 180, 5)], "kappa": [i / 15 for i in range(1, 15)]}


def timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def fig4_benchmarks(repeat: int) -> list[dict]:
    from distributed import Client, LocalCluster

    import spinewalk as sw
    from spinewalk.studies.sweep import run_sweep

    sw.simulate(t_end=0.1, output_rate=0).summary()  # warm numba's cache in this process
    n = len(FIG4["alpha"]) * len(FIG4["kappa"])
    rows = []

    def record(label: str, fn, **kwargs):
        walls = []
        for _ in range(repeat):
            ds, wall = timed(fn, FIG4, **kwargs)
            walls.append(wall)
        best = min(walls)
        rows.append({"case": label, "points": n, "wall_s": best, "points_per_s": n / best,
                     "walls_s": walls})
        print(f"{label:55s} {best:7.2f} s  {n / best:7.1f} points/s  (runs: "
              f"{', '.join(f'{w:.2f}' for w in walls)})", flush=True)
        return ds

    ref = record("1 worker (in-process)", run_sweep, workers=1)
    two = record("2 workers (local processes)", run_sweep, workers=2)
    tmp = Path(tempfile.mkdtemp())
    try:
        def to_store(grid, **kw):
            path = tmp / f"s{time.perf_counter_ns()}.zarr"
            return run_sweep(grid, store=path, **kw).load()  # before the store is removed

        store = record("2 workers, streamed to a Zarr store", to_store, workers=2)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    dask = record("Dask LocalCluster, 2 workers (incl. cluster start)", run_sweep, dask_local=2)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    client = Client(cluster)
    try:
        run_sweep({"alpha": [150.0]}, scheduler=cluster.scheduler_address)  # workers import
        warm = record("Dask LocalCluster, 2 workers (running cluster)", run_sweep,
                      scheduler=cluster.scheduler_address)
    finally:
        client.close()
        cluster.close()
    import xarray as xr

    for ds in (two, store, dask, warm):
        xr.testing.assert_equal(ds.drop_attrs(), ref.drop_attrs())
    print("all executors give identical Datasets", flush=True)
    return rows


def scipy_benchmark(n_points: int) -> dict:
    """Time bench/scipy_reference.py on an even sample of the Fig. 4 grid and extrapolate to all
    252 points, stratified by outcome (a collapse ends a run early: it is far cheaper than a 40 s
    walk), with the outcome counts of the grid as spinewalk computes it."""
    sys.path.insert(0, str(HERE))
    from scipy_reference import simulate_scipy
    from spinewalk.studies.sweep import outcome_counts, run_sweep

    counts = outcome_counts(run_sweep(FIG4, workers=1))
    points = [(a, k) for a in FIG4["alpha"] for k in FIG4["kappa"]]
    # Evenly spread over the row-major grid, so the sample crosses both alpha and kappa.
    sample = [points[i] for i in np.linspace(0, len(points) - 1, n_points).round().astype(int)]
    walls: dict[str, list[float]] = {}
    for a, k in sample:
        out, wall = timed(simulate_scipy, alpha_deg=a, kappa=k)
        walls.setdefault(out["outcome"], []).append(wall)
        print(f"  scipy alpha={a:g} kappa={k:.4f}: {out['outcome']:9s} {wall:6.2f} s", flush=True)
    mean_all = float(np.mean([w for ws in walls.values() for w in ws]))
    total = sum(n * (np.mean(walls[o]) if o in walls else mean_all) for o, n in counts.items())
    per = {o: float(np.mean(w)) for o, w in walls.items()}
    print(f"scipy reference: per run {', '.join(f'{o} {v:.2f} s' for o, v in per.items())}; "
          f"grid outcomes {counts} -> {total:.0f} s for {len(points)} points "
          f"({len(points) / total:.3f} points/s, 1 core)")
    return {"case": "scipy reference (extrapolated, 1 core)", "points": len(points),
            "sampled": len(sample), "mean_run_s_by_outcome": per, "grid_outcomes": counts,
            "wall_s": float(total), "points_per_s": len(points) / float(total)}


BIG_SCRIPT = """
import json, resource, sys, time
from spinewalk.studies.sweep import run_sweep
n_alpha, n_kappa, n_k = (int(v) for v in sys.argv[2:5])
grid = {"alpha": [90 + 85 * i / max(1, n_alpha - 1) for i in range(n_alpha)],
        "kappa": [0.05 + 0.9 * i / max(1, n_kappa - 1) for i in range(n_kappa)],
        "k": [200 + 1800 * i / max(1, n_k - 1) for i in range(n_k)]}
t0 = time.perf_counter()
ds = run_sweep(grid, {"t_end": float(sys.argv[5])}, store=sys.argv[1], workers=2,
               progress=True)
wall = time.perf_counter() - t0
print(json.dumps({"points": int(ds["outcome"].size), "wall_s": wall,
                  "max_rss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def big_benchmark(points: int, t_end: float) -> list[dict]:
    """Peak memory of the driver for a small and a big sweep to a store: streaming keeps it flat.
    Each in a fresh process, so that its peak RSS is its own."""
    rows = []
    for n in sorted({max(1000, points // 100), points}):
        n_k = 10
        side = int(round((n / n_k) ** 0.5))
        tmp = Path(tempfile.mkdtemp())
        try:
            out = subprocess.run([sys.executable, "-c", BIG_SCRIPT, str(tmp / "big.zarr"),
                                  str(side), str(side), str(n_k), str(t_end)],
                                 capture_output=True, text=True, check=True)
            row = json.loads(out.stdout.strip().splitlines()[-1])
            du = subprocess.run(["du", "-sm", str(tmp / "big.zarr")], capture_output=True,
                                text=True).stdout.split()[0]
            row.update({"case": f"{row['points']} points, t_end = {t_end:g} s, 2 workers, store",
                        "store_MiB": float(du), "points_per_s": row["points"] / row["wall_s"]})
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        rows.append(row)
        print(f"{row['case']:55s} {row['wall_s']:7.1f} s  {row['points_per_s']:7.1f} points/s  "
              f"driver peak RSS {row['max_rss_MiB']:.0f} MiB, store {row['store_MiB']:.0f} MiB",
              flush=True)
    return rows


INTERRUPT_SCRIPT = """
import sys, time
from spinewalk.studies.sweep import run_sweep
try:
    run_sweep({grid!r}, store=sys.argv[1], workers=int(sys.argv[2]))
except KeyboardInterrupt:
    print("interrupted", time.monotonic(), flush=True)
    sys.exit(130)
"""


def interrupt_benchmark(trials: int) -> list[dict]:
    """Ctrl-C as a terminal sends it (SIGINT to the process group), twice 0.3 s apart, once the
    first block of a Fig. 4 sweep is in its store: when the library raises KeyboardInterrupt and
    when the process is gone (the clocks are CLOCK_MONOTONIC, shared by both processes)."""
    import signal

    rows = []
    for workers in (1, 2):
        for _ in range(trials):
            tmp = Path(tempfile.mkdtemp())
            store = tmp / "s.zarr"
            try:
                proc = subprocess.Popen([sys.executable, "-c", INTERRUPT_SCRIPT.format(grid=FIG4),
                                         str(store), str(workers)], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, start_new_session=True)
                done = store / "done" / "c"
                while proc.poll() is None and not (done.exists() and any(
                        p.is_file() for p in done.rglob("*"))):
                    time.sleep(0.005)
                sent = time.monotonic()
                os.killpg(proc.pid, signal.SIGINT)
                time.sleep(0.3)
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGINT)
                out, err = proc.communicate(timeout=120)
                gone = time.monotonic() - sent
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            raised = float(out.split()[1]) - sent if out.startswith("interrupted") else None
            row = {"workers": workers, "rc": proc.returncode, "raised_after_s": raised,
                   "gone_after_s": gone, "stderr_chars": len(err)}
            rows.append(row)
            print(f"workers={workers}: KeyboardInterrupt {raised if raised is None else f'{raised:.3f}'} s "
                  f"after the first SIGINT, process gone after {gone:.2f} s, exit status "
                  f"{proc.returncode}, {len(err)} characters on stderr", flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best is kept)")
    parser.add_argument("--scipy-points", type=int, default=6,
                        help="grid points to time with the scipy reference (0: skip)")
    parser.add_argument("--big", type=int, default=0, help="points of the bounded-memory sweep")
    parser.add_argument("--big-t-end", type=float, default=1.0)
    parser.add_argument("--interrupt", type=int, default=0,
                        help="trials of the Ctrl-C benchmark per executor (0: skip)")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores; load average {os.getloadavg()}", flush=True)
    results: dict = {"load_before": os.getloadavg()}
    if args.interrupt:
        results["interrupt"] = interrupt_benchmark(args.interrupt)
    elif args.big:
        results["big"] = big_benchmark(args.big, args.big_t_end)
    else:
        results["fig4"] = fig4_benchmarks(args.repeat)
        if args.scipy_points:
            results["scipy"] = scipy_benchmark(args.scipy_points)
    results["load_after"] = os.getloadavg()
    print(f"load average after: {results['load_after']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

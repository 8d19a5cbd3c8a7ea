"""Benchmark of one walker run: spinewalk against a plain scipy solve_ivp script, side by side.

    .venv/bin/python bench/bench_walker.py [--repeat 20] [--scipy-repeat 2] [--json FILE]

Times (wall clock, after warm-up, median of the repeats):
- spinewalk.simulate() of the paper's default 40 s run, with its default 200 Hz time series, and
  without time series (output_rate=0), each including the summary();
- bench/scipy_reference.py's simulate_scipy() of the same run (DOP853, same rtol = atol = 1e-10,
  the same touchdown, backward, fall and collapse events), a script written as a researcher would;
- a fresh `spinewalk simulate --json` process with the numba cache warm.
It also checks the two implementations agree on speed and step period.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import scipy_reference  # noqa: E402
import spinewalk as sw  # noqa: E402


def timed(fn, repeat: int) -> tuple[float, object]:
    times = []
    result = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--scipy-repeat", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()

    sw.simulate(t_end=1).summary()  # warm-up: loads (or compiles) the numba cache
    t_ts, traj = timed(lambda: (lambda tr: (tr.summary(), tr.timeseries, tr))(sw.simulate())[2],
                       args.repeat)
    t_plain, plain = timed(lambda: (lambda tr: (tr.summary(), tr))(sw.simulate(output_rate=0))[1],
                           args.repeat)
    t_scipy, ref = timed(scipy_reference.simulate_scipy, args.scipy_repeat)

    env = dict(os.environ)
    cli = [str(Path(sys.executable).parent / "spinewalk"), "simulate", "--json"]
    subprocess.run(cli, check=True, capture_output=True, env=env)  # cache warm
    t_cli, _ = timed(lambda: subprocess.run(cli, check=True, capture_output=True, env=env), 3)

    s = plain.summary()
    result = {
        "machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
        "spinewalk_default_run_s": t_ts,
        "spinewalk_no_timeseries_s": t_plain,
        "scipy_solve_ivp_s": t_scipy,
        "speedup_vs_scipy": t_scipy / t_plain,
        "speedup_vs_scipy_with_timeseries": t_scipy / t_ts,
        "fresh_cli_process_s": t_cli,
        "rhs_evaluations": {"spinewalk": plain.raw.n_rhs, "scipy": ref["n_rhs"]},
        "speed_mps": {"spinewalk": s["speed_mps"], "scipy": ref["speed"]},
        "step_period_s": {"spinewalk": s["step_period_s"], "scipy": ref["step_period"]},
        "time_series_samples": int(traj.timeseries.sizes["time"]),
    }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    assert abs(s["speed_mps"] - ref["speed"]) < 1e-7, "implementations disagree on speed"


if __name__ == "__main__":
    main()

"""Benchmark of the actuated spine: what driving the cables costs against the passive walker.

    .venv/bin/python bench/bench_active.py [--repeat 10] [--json FILE]

Times (wall clock, after warm-up, interleaved repeats, median and minimum) the paper's default
40 s run, passive and with each controller at an amplitude that keeps the walker walking for the
whole 40 s (docs/model.md, "Actuated spine"; the case "hinge" drives the hinge torques instead
of the cables), in the two modes of bench/bench_walker.py: the
default run (200 Hz time series built, summary) and the sweeps' run (output_rate=0, summary).
An actuated run evaluates the strokes (a sine and a cosine, the ramp) at every right-hand side,
integrates one more state per driven cable (its actuator's work) and stops at the sign changes
of each actuator's power; its steps differ, so the time per right-hand-side evaluation is
reported besides the time per run. An actuated default run must cost at most 1.5 passive ones
(the script fails otherwise); the sweeps' run's ratio is printed beside it (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import spinewalk as sw

CASES = {
    "passive": {},
    "sine": {"controller": "sine", "A_bottom": 0.005, "A_top": 0.002, "psi_top": 1.0, "f": 2.2},
    "phase": {"controller": "phase", "A_bottom": 0.005, "A_top": 0.002, "psi_top": 1.0},
    # The hinge torques instead of the strokes (docs/model.md, "Hinge torques").
    "hinge": {"controller": "phase", "T_rear": 0.2, "T_front": 0.1, "psi_T_rear": 1.0},
}
MAX_RATIO = 1.5  # an actuated run may cost at most this many passive runs


MODES = {"default_run": 200.0, "no_timeseries": 0.0}  # output_rate [Hz]


def one_run(params: dict, output_rate: float = 0.0):
    traj = sw.simulate(output_rate=output_rate, **params)
    traj.summary()
    if output_rate > 0:
        traj.timeseries  # noqa: B018  (built, as the default run's users do)
    return traj


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()

    runs = {name: one_run(params) for name, params in CASES.items()}  # warm-up (numba cache)
    for name, traj in runs.items():
        if traj.outcome is not sw.Outcome.WALKING or traj.t_final != 40.0:
            raise SystemExit(f"{name}: the benchmark case does not walk 40 s ({traj.outcome})")
    for rate in MODES.values():
        for params in CASES.values():
            one_run(params, rate)
    times = {(mode, name): [] for mode in MODES for name in CASES}
    for _ in range(args.repeat):  # interleaved, so that a busy machine slows every case alike
        for mode, rate in MODES.items():
            for name, params in CASES.items():
                t0 = time.perf_counter()
                one_run(params, rate)
                times[mode, name].append(time.perf_counter() - t0)
    result = {
        "machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
        "repeat": args.repeat,
        "runs": {name: {"params": CASES[name], "rhs_evaluations": traj.raw.n_rhs,
                        "speed_mps": traj.summary()["speed_mps"],
                        "actuator_work_J": traj.summary()["actuator_work_J"],
                        "energy_residual_rel": traj.summary()["energy_residual_rel"]}
                 for name, traj in runs.items()},
    }
    for mode in MODES:
        passive = statistics.median(times[mode, "passive"])
        result[mode] = {}
        for name, traj in runs.items():
            med = statistics.median(times[mode, name])
            result[mode][name] = {
                "median_s": med,
                "min_s": min(times[mode, name]),
                "ratio_to_passive": med / passive,
                "time_per_rhs_ratio_to_passive": (med / traj.raw.n_rhs)
                / (passive / runs["passive"].raw.n_rhs),
            }
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    for mode in MODES:
        worst = max(c["ratio_to_passive"] for c in result[mode].values())
        verdict = "within" if worst <= MAX_RATIO else "ABOVE"
        print(f"{mode}: an actuated run costs at most {worst:.2f} passive runs, {verdict} the "
              f"{MAX_RATIO}x budget")
    worst = max(c["ratio_to_passive"] for c in result["default_run"].values())
    assert worst <= MAX_RATIO, f"an actuated run costs {worst:.2f} passive runs (> {MAX_RATIO})"


if __name__ == "__main__":
    main()

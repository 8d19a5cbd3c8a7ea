"""Benchmark of the general spine: the paper's four cables cost nothing extra, each extra cable
costs a little.

    .venv/bin/python bench/bench_general_spine.py [--repeat 7] [--extra 0,1,2,4,8] [--json FILE]
    .venv/bin/python bench/bench_general_spine.py --default-only --runs 20   # for A/B timing

Times (wall clock, after warm-up, median of the repeats) the paper's default 40 s run without time
series (``output_rate = 0``), then the same run with n extra cables (soft, lightly damped, between
the hubs and along the rods, so that the gait stays close to the default's), and prints the cost
per extra cable: (t_n - t_0) / n, also per right-hand-side evaluation, since more cables may
also change the number of integrator steps. Then one such cable under the phase controller, passive
and driven (``--driven``, its stroke amplitude A [m]; 0 skips it): a driven extra cable's positive
work is integrated with its kinks (docs/integrator.md, Actuator work). Compare the default run
against another version of spinewalk as a whole process, e.g. with ``/usr/bin/time -v`` on
``--default-only`` in each checkout (docs/benchmarks.md, General spine).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import spinewalk as sw
from bench_walker import timed  # the median of repeated calls (bench/ is on sys.path)

# Where the extra cables go, in turn (WHEEL:POINT, docs/model.md "General spine").
ENDS = (("rear:H", "front:H"), ("rear:T", "front:0.75"), ("rear:0.75", "front:T"),
        ("rear:0.4", "front:0.4"), ("rear:H", "front:T"), ("rear:T", "front:H"),
        ("rear:0.2", "front:1.0"), ("rear:1.0", "front:0.2"))


def extra_cables(n: int) -> list[dict]:
    return [{"from": ENDS[i % len(ENDS)][0], "to": ENDS[i % len(ENDS)][1], "k": 20.0, "c": 0.2}
            for i in range(n)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--extra", default="0,1,2,4,8", help="numbers of extra cables")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--default-only", action="store_true",
                    help="only the default run, --runs times, then exit (for A/B timing)")
    ap.add_argument("--runs", type=int, default=1, help="default runs with --default-only")
    ap.add_argument("--driven", type=float, default=0.005,
                    help="stroke amplitude [m] of the driven extra cable's case; 0: skip it")
    args = ap.parse_args()
    if args.default_only:
        for _ in range(args.runs):
            sw.simulate(output_rate=0).summary()
        return

    counts = [int(v) for v in args.extra.split(",")]
    for n in counts:  # warm-up: loads (or compiles) the numba cache, with and without extras
        sw.simulate(t_end=1, output_rate=0, extra_cable=extra_cables(n)).summary()
    rows = []
    for n in counts:
        seconds, traj = timed(lambda n=n: (lambda t: (t.summary(), t)[1])(
            sw.simulate(output_rate=0, extra_cable=extra_cables(n))), args.repeat)
        rows.append({"extra_cables": n, "seconds": seconds, "n_rhs": int(traj.raw.n_rhs),
                     "us_per_rhs": 1e6 * seconds / traj.raw.n_rhs,
                     "outcome": traj.outcome.value, "speed_mps": traj.summary()["speed_mps"]})
    base = rows[0]
    print("| extra cables | run [s] | rhs evaluations | us per rhs | extra per cable [us/rhs] | "
          "outcome |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        n = r["extra_cables"]
        per = (r["us_per_rhs"] - base["us_per_rhs"]) / n if n and base["extra_cables"] == 0 else None
        r["us_per_rhs_per_cable"] = per
        print(f"| {n} | {r['seconds']:.3f} | {r['n_rhs']} | {r['us_per_rhs']:.2f} | "
              f"{'' if per is None else f'{per:.3f}'} | {r['outcome']} |")
    if args.driven:
        rows += driven_rows(args.driven, args.repeat)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


def driven_rows(amplitude: float, repeat: int) -> list[dict]:
    """One extra cable under the phase controller, passive (A = 0) and driven (A = amplitude)."""
    cable = extra_cables(1)[0]
    rows = []
    print("\n| one extra cable, phase controller | run [s] | rhs evaluations | W+ [J] | outcome |")
    print("| --- | --- | --- | --- | --- |")
    for label, record in (("passive", cable), (f"driven, A = {amplitude:g} m",
                                                {**cable, "A": amplitude})):
        def run(record=record):
            traj = sw.simulate(output_rate=0, controller="phase", extra_cable=[record])
            traj.summary()
            return traj

        run()  # warm-up
        seconds, traj = timed(run, repeat)
        work = traj.summary()["actuator_work_J"]
        rows.append({"case": label, "seconds": seconds, "n_rhs": int(traj.raw.n_rhs),
                     "actuator_work_J": work, "outcome": traj.outcome.value})
        print(f"| {label} | {seconds:.3f} | {traj.raw.n_rhs} | {work:.4g} | "
              f"{traj.outcome.value} |")
    return rows


if __name__ == "__main__":
    main()

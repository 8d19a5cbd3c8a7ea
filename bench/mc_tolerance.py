"""Does the Monte Carlo tolerance change what Monte Carlo measures? Runs on the same terrains at
the default rtol = atol = 1e-10 and at looser ones, compared run by run.

    .venv/bin/python bench/mc_tolerance.py [--sigma 0.05] [--terrain random|steps] [--runs 300]
        [--max-steps 1000] [--tolerances 1e-10,1e-7,1e-6]

Each run is ``simulate`` with ``analysis.mfpt.run_params`` (no time series, capped at
--max-steps front steps, terrain_seed = 0 .. runs - 1) at the tolerance set explicitly. For each
tolerance after the first (the reference) it prints the CPU seconds of its runs, S, F and the
MFPT S / F, how many runs differ from the reference in outcome or step count (with the two), and
for the runs that agree the largest difference in their time of failure, per outcome.
"""

from __future__ import annotations

import argparse
import time

import spinewalk as sw
from spinewalk.analysis.mfpt import run_params


def runs_at(sigma: float, terrain: str, runs: int, max_steps: int, tol: float):
    base = run_params(sw.make_config(terrain_sigma=sigma, terrain=terrain, rtol=tol, atol=tol),
                      max_steps)
    c0 = time.process_time()
    out = [sw.simulate(**base, terrain_seed=i).summary() for i in range(runs)]
    cpu = time.process_time() - c0
    return [(o["outcome"], o["n_steps_front"], o["t_end_s"]) for o in out], cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sigma", type=float, default=0.05)
    ap.add_argument("--terrain", choices=("random", "steps"), default="random")
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--max-steps", type=int, default=1000)
    ap.add_argument("--tolerances", default="1e-10,1e-7,1e-6")
    a = ap.parse_args()
    tols = [float(t) for t in a.tolerances.split(",")]
    runs_at(a.sigma, a.terrain, 2, 10, tols[0])  # warm-up: the numba cache loaded
    ref = None
    for tol in tols:
        rows, cpu = runs_at(a.sigma, a.terrain, a.runs, a.max_steps, tol)
        S = sum(r[1] for r in rows)
        F = sum(r[0] != "walking" for r in rows)
        line = f"tol {tol:g}: CPU {cpu:.1f} s, S = {S}, F = {F}, MFPT {S / max(F, 1):.4g}"
        if ref is None:
            ref = rows
            print(line + " (reference)")
            continue
        differ = [(i, x[:2], y[:2]) for i, (x, y) in enumerate(zip(rows, ref)) if x[:2] != y[:2]]
        worst: dict[str, float] = {}
        for x, y in zip(rows, ref):
            if x[:2] == y[:2] and x[0] != "walking":
                worst[x[0]] = max(worst.get(x[0], 0.0), abs(x[2] - y[2]))
        times = ", ".join(f"{k} {v:.1e} s" for k, v in sorted(worst.items()))
        print(f"{line}; {len(differ)} of {a.runs} runs differ {differ[:4]}; "
              f"largest failure-time difference: {times or 'none'}")


if __name__ == "__main__":
    main()

"""Cross-check spinewalk against the independent scipy implementation on random walkers.

    .venv/bin/python bench/crosscheck_reference.py [--cases 16] [--t-end 12] [--seed 7]

For each random walker (N, phi, m_l, k, c, a, alpha, kappa) both implementations run from Eq. 22
at rtol = atol = 1e-10; the outcome must agree, the end (failure) time to 1 ms, the speed to
1e-4 m/s. A mismatch is printed with both step-period series: irregular (chaotic) gaits diverge
between any two correct integrators after a few steps, which shows as unequal step periods and a
result that changes with the tolerance in both.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import scipy_reference as ref  # noqa: E402
import spinewalk as sw  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cases", type=int, default=16)
    ap.add_argument("--t-end", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    mismatches = 0
    for i in range(args.cases):
        kw = dict(N=int(rng.choice([6, 8, 10, 12])), phi=float(rng.uniform(0.03, 0.2)),
                  m_l=float(rng.uniform(0.1, 1.5)), k=float(rng.uniform(50, 3000)),
                  c=float(rng.uniform(0, 15)), a=float(rng.choice([0.0, 0.1])))
        alpha = float(rng.uniform(90, 175))
        kappa = float(rng.uniform(0.2, 0.9))
        kw["phi"] = min(kw["phi"], 0.5 * np.pi / kw["N"])
        ours = sw.simulate(alpha=alpha, kappa=kappa, t_end=args.t_end, output_rate=0, **kw)
        s = ours.summary()
        theirs = ref.simulate_scipy(alpha_deg=alpha, kappa=kappa, t_end=args.t_end, **kw)
        dv = (None if s["speed_mps"] is None or not np.isfinite(theirs["speed"])
              else s["speed_mps"] - theirs["speed"])
        ok = (s["outcome"] == theirs["outcome"] and abs(s["t_end_s"] - theirs["t_final"]) < 1e-3
              and (dv is None or abs(dv) < 1e-4))
        mismatches += not ok
        print(f"{i:3d} {'ok ' if ok else 'MISMATCH'} {s['outcome']:>10} {theirs['outcome']:>10} "
              f"t {s['t_end_s']:.6f} {theirs['t_final']:.6f} dspeed {dv} gait {s['gait_period']} "
              f"alpha {alpha:.1f} kappa {kappa:.3f} {kw}")
        if not ok and s["speed_mps"] is not None:
            ev = ours.events
            front = ev.time.values[(ev.wheel.values == "front") & (ev.direction.values == 1)]
            print("     step periods, ours:  ", np.round(np.diff(front[-8:]), 5))
            print("     step periods, scipy: ", np.round(np.diff(theirs["front_impacts"][-8:]), 5))
    print(f"{mismatches} of {args.cases} cases differ")


if __name__ == "__main__":
    main()

"""How well random runs close their energy balance (docs/model.md, The integrator).

    .venv/bin/python bench/energy_scan.py [--runs 300] [--seed 7]

Draws random designs (alpha 100-175 deg, kappa 0.1-0.9, k 50-1000 N/m, c 0-20 N s/m, linear or
tension-only cables; half of them driven by the phase controller with N 8-19, phi 0 or 0.1,
strokes up to 3 cm and random phases), runs each for 40 s and prints, per cable law and
controller, how many runs close their balance worse than 1e-8 of E(0), and the worst ones.
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

import spinewalk as sw
from spinewalk.model.params import ParameterError

CABLES = ("top", "front", "bottom", "rear")


def draw(rng: np.random.Generator) -> dict:
    p = dict(alpha=float(rng.uniform(100, 175)), kappa=float(rng.uniform(0.1, 0.9)),
             cable=str(rng.choice(["linear", "tension_only"])), k=float(rng.uniform(50, 1000)),
             c=float(rng.uniform(0, 20)), output_rate=0)
    if rng.random() < 0.5:
        p.update(controller="phase", t_ramp=float(rng.uniform(0, 1)), N=int(rng.integers(8, 20)),
                 phi=float(rng.choice([0.0, 0.1])))
        for c in CABLES:
            p["A_" + c] = float(rng.uniform(-0.03, 0.03))
            p["psi_" + c] = float(rng.uniform(0, 6.28))
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    for _ in range(args.runs):
        p = draw(rng)
        try:
            tr = sw.simulate(**p)
        except ParameterError:  # a drawn stroke that makes a natural length negative
            continue
        rows.append((abs(tr.energy_balance["residual_rel"]), p, tr.summary()))
    counts = collections.Counter((p["cable"], p.get("controller", "none"), r > 1e-8)
                                 for r, p, _ in rows)
    print(f"{len(rows)} runs")
    for cable in ("linear", "tension_only"):
        for ctrl in ("none", "phase"):
            bad, good = counts[(cable, ctrl, True)], counts[(cable, ctrl, False)]
            worst = max((r for r, p, _ in rows if p["cable"] == cable
                         and p.get("controller", "none") == ctrl), default=float("nan"))
            print(f"{cable:12s} {ctrl:5s}: {bad:3d} of {bad + good:3d} above 1e-8, "
                  f"worst {worst:.2g}")
    print("worst runs: |residual|/E(0), outcome, damping loss [J], smallest normal force [N]")
    for r, p, s in sorted(rows, key=lambda row: -row[0])[:8]:
        print(f"  {r:.2g}  {s['outcome']}  {s['damping_loss_J']:.4g}  "
              f"{s['min_normal_force_N']:.3g}  {p['cable']} {p.get('controller', 'none')}")


if __name__ == "__main__":
    main()

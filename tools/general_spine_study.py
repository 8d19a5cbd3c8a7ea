"""The general spine's short study (docs/general_spine.md): the period-1 cycle's speed and largest
Floquet multiplier against

1. the top/bottom stiffness ratio k_top / k_bottom at a fixed mean (k_top + k_bottom) / 2 = k;
2. the front/rear hub mass ratio m_front / m_rear at a fixed total hub mass m_front + m_rear = 2 m;
3. the stiffness of an extra hub-to-hub cable (rear:H - front:H), its damping c = k / 100 s as
   the paper's cables' (k = 0: the paper's spine).

    .venv/bin/python tools/general_spine_study.py --out docs    # then tools/compress_images.py

Each point is a limit cycle (Newton shooting with the exact Jacobian), started from the default
walker's run; the table of numbers it prints is the one docs/general_spine.md shows.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import spinewalk as sw  # noqa: E402
from spinewalk.analysis import gait  # noqa: E402

K_MEAN = 500.0  # N/m, the paper's k
M_HUB = 0.5  # kg, the paper's m
RATIOS = (0.25, 0.4, 0.63, 1.0, 1.6, 2.5, 4.0)
HUB_K = (0.0, 50.0, 100.0, 200.0, 400.0, 800.0)
C_PER_K = 0.01  # s: the hub-to-hub cable's damping in proportion, as the paper's c / k

STUDIES = {
    "stiffness": ("top/bottom stiffness ratio k_top / k_bottom (mean 500 N/m)", RATIOS, True,
                  lambda r: {"k_top": 2 * K_MEAN * r / (1 + r), "k_bottom": 2 * K_MEAN / (1 + r)}),
    "mass": ("front/rear hub mass ratio m_front / m_rear (sum 1 kg)", RATIOS, True,
             lambda r: {"m_front": 2 * M_HUB * r / (1 + r), "m_rear": 2 * M_HUB / (1 + r)}),
    "hub_cable": ("stiffness of a hub-to-hub cable rear:H - front:H [N/m]", HUB_K, False,
                  lambda k: {"extra_cable": [{"from": "rear:H", "to": "front:H", "k": k,
                                              "c": k * C_PER_K}]}),
}


def point(params: dict) -> tuple[float, float, bool]:
    """(speed [m/s], largest multiplier's modulus, stable) of the cycle, NaN where none is found."""
    try:
        cycle = gait.limit_cycle(sw.make_config(**params))
    except gait.GaitError:
        return math.nan, math.nan, False
    return cycle.speed_mps, cycle.spectral_radius, cycle.stable


def figure(name: str, out: Path) -> list[tuple]:
    label, values, log, params = STUDIES[name]
    rows = [(v, *point(params(v))) for v in values]
    fig, (a, b) = plt.subplots(2, 1, figsize=(5.0, 4.4), sharex=True)
    x = [r[0] for r in rows]
    a.plot(x, [r[1] for r in rows], "o-", color="C0")
    a.set_ylabel("speed [m/s]")
    b.plot(x, [r[2] for r in rows], "s-", color="C3")
    b.axhline(1.0, color="0.5", lw=0.8, ls="--")
    b.set_ylabel("largest |multiplier|")
    b.set_xlabel(label)
    if log:
        b.set_xscale("log")
        b.set_xticks(list(values), [f"{v:g}" for v in values])
        b.minorticks_off()
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / f"general_spine_{name}.png", dpi=90)
    plt.close(fig)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs"))
    parser.add_argument("--only", choices=list(STUDIES), action="append")
    args = parser.parse_args()
    for name in args.only or list(STUDIES):
        print(f"## {name}: {STUDIES[name][0]}")
        print("| value | speed [m/s] | largest abs(multiplier) | stable |")
        print("| --- | --- | --- | --- |")
        for v, speed, rho, stable in figure(name, args.out):
            print(f"| {v:g} | {speed:.4f} | {rho:.4f} | {'yes' if stable else 'no'} |",
                  flush=True)


if __name__ == "__main__":
    main()

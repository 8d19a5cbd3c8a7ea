"""Start-up time of the command line with a warm numba cache (docs/benchmarks.md, "Start-up").

Runs each command ``--repeat`` times in fresh processes (after one warm-up run that fills the
numba cache if it is cold) and prints the best and the median wall time. It also reports which
heavy stacks ``spinewalk --help`` imports (none of numba, xarray, matplotlib, zarr, dask should
be there) and where the time of ``spinewalk simulate --json`` goes.

    .venv/bin/python bench/bench_startup.py --repeat 10
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

SPINEWALK = str(Path(sys.executable).with_name("spinewalk"))
COMMANDS = {
    "spinewalk --help": [SPINEWALK, "--help"],
    "spinewalk simulate --json": [SPINEWALK, "simulate", "--json"],
}
TARGETS_S = {"spinewalk --help": 0.4, "spinewalk simulate --json": 0.8}  # issue 7's targets
HEAVY = ("numba", "xarray", "matplotlib", "zarr", "dask", "scipy", "pandas", "panel", "bokeh")
BREAKDOWN = """
import time
t0 = time.perf_counter()
import numba
t1 = time.perf_counter()
import spinewalk as S
t2 = time.perf_counter()
traj = S.simulate()
t3 = time.perf_counter()
traj.summary()
t4 = time.perf_counter()
S.simulate().summary()
t5 = time.perf_counter()
print(f"import numba {t1 - t0:.3f} s, import spinewalk.simulate {t2 - t1:.3f} s, first run "
      f"(numba loads its registries and the cached kernels) {t3 - t2:.3f} s, summary "
      f"{t4 - t3:.3f} s, a second run with summary {t5 - t4:.3f} s")
"""


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args()
    for name, cmd in COMMANDS.items():
        wall(cmd)  # warm-up: fills the numba cache if cold
        times = sorted(wall(cmd) for _ in range(args.repeat))
        verdict = "meets" if statistics.median(times) < TARGETS_S[name] else "misses"
        print(f"{name:28s} best {times[0]:.3f} s, median {statistics.median(times):.3f} s "
              f"({args.repeat} runs; target {TARGETS_S[name]} s: {verdict})")
    probe = ("import sys; import spinewalk.cli; "
             f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True,
                            text=True).stdout.strip()
    print(f"heavy stacks imported by the CLI's --help path: {loaded}")
    print(subprocess.run([sys.executable, "-c", BREAKDOWN], check=True, capture_output=True,
                         text=True).stdout.strip())


if __name__ == "__main__":
    main()

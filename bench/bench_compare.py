"""CPU time of the default run in one source tree, to compare two versions in one session.

Run it alternately against two checkouts, each with its own numba cache, e.g. the base of a change
in a detached worktree and the working tree (docs/benchmarks.md):

    git worktree add --detach /tmp/base BASE_COMMIT
    NUMBA_CACHE_DIR=/tmp/nc_base .venv/bin/python bench/bench_compare.py /tmp/base/src
    .venv/bin/python bench/bench_compare.py src

Prints the best of 30 ``time.process_time()`` measurements of ``simulate(...).summary()`` without
and with the 200 Hz time series (after one warm-up run of each).
"""

import sys
import time

sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else "src")
import spinewalk as sw  # noqa: E402


def best(n: int, **params) -> float:
    fastest = float("inf")
    for _ in range(n):
        t0 = time.process_time()
        sw.simulate(**params).summary()
        fastest = min(fastest, time.process_time() - t0)
    return fastest


if __name__ == "__main__":
    sw.simulate().summary()
    sw.simulate(output_rate=0).summary()
    print(f"{sw.__file__}: no time series {best(30, output_rate=0) * 1e3:.2f} ms, "
          f"with it {best(30) * 1e3:.2f} ms")

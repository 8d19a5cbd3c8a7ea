"""CPU time of the default run in one source tree, to compare two versions in one session.

Run it alternately against two checkouts, each with its own numba cache, e.g. the base of a change
in a detached worktree and the working tree (docs/benchmarks.md):

    git worktree add --detach /tmp/base BASE_COMMIT
    NUMBA_CACHE_DIR=/tmp/nc_base .venv/bin/python bench/bench_compare.py /tmp/base/src
    .venv/bin/python bench/bench_compare.py src

Prints the best of 30 ``time.process_time()`` measurements of ``simulate(...).summary()`` without
and with the 200 Hz time series (after one warm-up run of each). ``--cases`` also times, without
time series, the actuated runs of bench/bench_active.py and two tension-only runs, with each run's
right-hand-side evaluations (equal counts in both trees: the same steps).
"""

import sys
import time

sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 and sys.argv[1] != "--cases" else "src")
import spinewalk as sw  # noqa: E402

CASES = {
    "phase": {"controller": "phase", "A_bottom": 0.005, "A_top": 0.002, "psi_top": 1.0},
    "sine": {"controller": "sine", "A_bottom": 0.005, "A_top": 0.002, "psi_top": 1.0, "f": 2.2},
    "hinge": {"controller": "phase", "T_rear": 0.2, "T_front": 0.1, "psi_T_rear": 1.0},
    "tension_only": {"cable": "tension_only", "alpha": 120, "kappa": 0.5},
    "tension_only_paper_fit": {"cable": "tension_only", "N": 9, "m_l": 0.3906, "l_c": 1.493,
                               "I_l": 0.0117, "a": 0.08663, "natural_length": "balance",
                               "prestress": 18.53, "stop_on_lift_off": True, "stall_time": 3.796},
}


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
    if "--cases" in sys.argv:
        for name, params in CASES.items():
            n_rhs = sw.simulate(output_rate=0, **params).raw.n_rhs
            print(f"  {name}: {best(30, output_rate=0, **params) * 1e3:.2f} ms, "
                  f"{n_rhs} evaluations")

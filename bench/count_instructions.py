"""A process that runs one walker case N times after a warm-up run, for counting instructions per
run with valgrind (docs/benchmarks.md): the difference between N = 4 and N = 0, over 4.

    NUMBA_CPU_NAME=generic valgrind --tool=cachegrind --cache-sim=no \\
        .venv/bin/python bench/count_instructions.py SRC N CASE

SRC: the ``src`` directory of the tree to measure (another checkout's, to compare versions; give
each tree its own NUMBA_CACHE_DIR and warm it first without valgrind); CASE: default,
tension_only or phase.
"""

import sys

sys.path.insert(0, sys.argv[1])
import spinewalk as sw  # noqa: E402

CASES = {"default": {}, "tension_only": {"cable": "tension_only", "alpha": 120, "kappa": 0.5},
         "phase": {"controller": "phase", "A_bottom": 0.005, "A_top": 0.002, "psi_top": 1.0}}

config = sw.make_config(output_rate=0.0, **CASES[sys.argv[3]])
sw.simulate(config).summary()
for _ in range(int(sys.argv[2])):
    sw.simulate(config).summary()

"""Imported by the sweep's forkserver before it forks workers: loads spinewalk and its compiled
kernels (numba's on-disk cache) once, so that every worker forked from it starts warm instead of
paying ~0.4 s each to load them."""

from .simulate import simulate

try:
    simulate(t_end=0.05, output_rate=0).summary()
except Exception:  # noqa: BLE001 - a worker then warms up on its first block instead
    pass

"""Poincare return map, limit cycles, Floquet multipliers and their continuation (docs/gait.md).

The public face of the gait analysis; the work is done in

- :mod:`.section`: the section (front touchdown) and its states (:class:`SectionState`: seven
  free coordinates and the foot gap, a parameter of a cycle), :class:`GaitError`;
- :mod:`.return_map`: :class:`ReturnMap` ``P^n`` (one compiled hybrid run) with its exact
  Jacobian (variational equations and saltation matrices, ``_kernel.variational``) and the
  finite-difference one (:func:`map_jacobian`);
- :mod:`.cycles`: Newton shooting, Floquet multipliers, :class:`LimitCycle`;
- :mod:`.branch`, :mod:`.continuation`: pseudo-arclength continuation with fold,
  period-doubling and Neimark-Sacker detection, branch switching, section borders;
- :mod:`.brute`: brute-force bifurcation diagrams (paper Fig. 8).
"""

from .branch import (
    CONTINUABLE,
    KINDS,
    Bifurcation,
    Branch,
    param_value,
    test_functions,
    with_param,
)
from .brute import BruteForce, brute_force
from .continuation import continuation, switch_at_period_doubling
from .cycles import (
    NEUTRAL_TOL,
    NEWTON_MAX_ITER,
    NEWTON_TOL,
    RCOND,
    LimitCycle,
    floquet,
    limit_cycle,
    match_eigenvalues,
    neutral_count,
    neutral_mask,
    newton,
    simulated_guess,
    sort_multipliers,
)
from .return_map import (
    FD_STEP,
    GAP_TOL,
    JACOBIANS,
    MAP_TIME_S,
    STANCE_EXTENSION,
    TIGHTER,
    MapStep,
    ReturnMap,
    fd_steps,
    map_jacobian,
)
from .section import (
    N_SECTION,
    SECTION_COORDS,
    GaitError,
    SectionState,
    gap_in_steps,
    rest_gap,
    section_of,
    section_state,
)

__all__ = [
    "CONTINUABLE", "FD_STEP", "GAP_TOL", "JACOBIANS", "KINDS", "MAP_TIME_S", "NEUTRAL_TOL",
    "NEWTON_MAX_ITER", "NEWTON_TOL", "N_SECTION", "RCOND", "SECTION_COORDS", "STANCE_EXTENSION",
    "TIGHTER", "Bifurcation", "Branch", "BruteForce", "GaitError", "LimitCycle", "MapStep",
    "ReturnMap", "SectionState", "brute_force", "continuation", "fd_steps", "floquet",
    "gap_in_steps", "limit_cycle", "map_jacobian", "match_eigenvalues", "neutral_count",
    "neutral_mask", "newton", "param_value", "rest_gap", "section_of", "section_state",
    "simulated_guess", "sort_multipliers", "switch_at_period_doubling", "test_functions",
    "with_param",
]

"""The compiled kernel (private): plain float arrays in, plain arrays out.

``layout`` names the slots of the packed arrays (``Packed``: the read-only model vector and the
run-state array); ``interrupt`` lets the compiled loop notice Ctrl-C; ``tableau`` and
``integrator`` are a generic DOP853 hybrid integrator that knows nothing of wheels; ``walker``,
``witness`` and ``impact`` are the model's right-hand side, guards (witness functions, in the
groups of ``layout.GUARD_TABLE``, and the judge of a run's fate) and reset map; ``events`` is what
the walker does at an event (judging, the switches' books, touchdown resets), shared by ``run``,
the hybrid run loop, and ``variational``, one return-map iterate with its exact Jacobian. The
public modules import this package as ``K`` and use the names re-exported here.

The layout's names (plain numbers and numpy arrays) load with the package; the compiled functions
load on first use (PEP 562), so that code needing only the layout (parameter packing, the command
line's help) does not import numba.
"""

import importlib

from . import _cache
from .layout import *  # noqa: F403

_cache.check()  # before any compiled module loads: no machine code of older sources (_cache)

# Compiled names re-exported here, by the module that defines them.
_LAZY = {
    "crossing": "witness", "guards": "witness", "judge": "witness",
    "half_inertia": "impact", "impact_map": "impact", "impact_reset": "impact",
    "observe": "run", "observe_extra": "run", "simulate_kernel": "run", "RunResult": "run",
    "advance_run": "run", "step_batch": "run", "extra_actuators": "walker",
    "extra_lengths": "walker",
    "Options": "integrator",
    "cable": "walker", "cable_lengths": "walker", "cable_tension": "walker",
    "kinetic_gravity": "walker", "mechanics_driven": "walker", "mechanics_work": "walker",
    "net_work": "walker", "ramp": "walker",
    "strokes": "walker", "actuators": "walker", "hinge_power": "walker",
    "elastic_energy": "walker", "energy": "walker", "ground_reaction": "walker",
    "half_kinematics": "walker", "mechanics": "walker", "mechanics_full": "walker",
    "point": "walker", "rhs": "walker", "memory_mode": "walker",
}
_MODULES = {"integrator", "interrupt", "run", "walker", "witness", "impact", "tableau",
            "variational", "hybrid", "events"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _MODULES:
        # ``hybrid`` is the generic integrator, under the name the run loop and analyses use.
        value = importlib.import_module(f".{'integrator' if name == 'hybrid' else name}",
                                        __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | _MODULES)

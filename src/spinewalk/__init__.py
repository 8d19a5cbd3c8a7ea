"""spinewalk: passive dynamic walking of a combined rimless wheel with a tensegrity spine.

One entry point for one run, :func:`simulate`, returning a :class:`Trajectory`; parameters are
the validated models :class:`Walker`, :class:`Spine`, :class:`Actuation` (the cable actuators) and
:class:`Run` (docs/model.md's names).

``import spinewalk`` and the command line's ``--help`` stay quick: the compiled kernel (numba)
loads with the first run, xarray with a trajectory's time series, and the studies, analyses and
figures on first use (PEP 562).
"""

import importlib

__version__ = "0.1.0"

from .model.geometry import State, natural_lengths, rest_state  # noqa: E402
from .model.outcomes import Cause, Outcome  # noqa: E402
from .model.params import (  # noqa: E402
    Actuation,
    Config,
    ParameterError,
    Run,
    Spine,
    Walker,
    load_toml,
    make_config,
)
from .model.presets import preset  # noqa: E402
from .simulate import Trajectory, simulate  # noqa: E402  (the function over its module's name)

# Layers beyond the walker: ``sw.gait`` is ``spinewalk.analysis.gait``, ``sw.sweep`` is
# ``spinewalk.studies.sweep``, ...
_MODULES = {"sweep": "studies.sweep", "reproduce": "studies.reproduce", "gait": "analysis.gait",
            "modes": "analysis.modes", "basins": "analysis.basins", "figures": "plots.figures",
            "animation": "plots.animation", "search": "search", "dynamics": "model.dynamics",
            "impact": "model.impact", "geometry": "model.geometry", "params": "model.params"}
__all__ = ["Actuation", "Cause", "Config", "Outcome", "ParameterError", "Run", "Spine", "State",
           "Trajectory", "Walker", "load_toml", "make_config", "natural_lengths", "preset",
           "rest_state", "simulate"]


# Functions of the layers beyond, by the module they live in (a function never shares its
# module's name: docs/architecture.md).
_FUNCTIONS = {"optimize": "search.study"}


def __getattr__(name: str):
    if name in _FUNCTIONS:
        value = getattr(importlib.import_module(f".{_FUNCTIONS[name]}", __name__), name)
    elif name in _MODULES:
        value = importlib.import_module(f".{_MODULES[name]}", __name__)
    else:
        raise AttributeError(f"module 'spinewalk' has no attribute '{name}'")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_MODULES) | set(_FUNCTIONS))

"""spinewalk: passive dynamic walking of a combined rimless wheel with a tensegrity spine.

One entry point for one run, :func:`simulate`, returning a :class:`Trajectory`; parameters are
the validated models :class:`Walker`, :class:`Spine`, :class:`Actuation` (the cable actuators) and
:class:`Run` (docs/model.md's names).

``import spinewalk`` and the command line's ``--help`` stay quick: the compiled kernel (numba)
loads with the first run, xarray with a trajectory's time series, and the studies, analyses and
figures on first use (PEP 562).
"""

import importlib
import sys
import types
from typing import TYPE_CHECKING

from ._version import __version__

# The walker's API, by the module each name lives in: loaded on first use (PEP 562), so that
# ``import spinewalk.cli`` (the command line's --help) does not load pydantic or numpy.
_NAMES = {"State": "model.geometry", "natural_lengths": "model.geometry",
          "rest_state": "model.geometry", "Cause": "model.outcomes", "Outcome": "model.outcomes",
          "Actuation": "model.params", "Config": "model.params", "ParameterError": "model.params",
          "Run": "model.params", "Spine": "model.params", "Walker": "model.params",
          "load_toml": "model.params", "make_config": "model.params", "preset": "model.presets",
          "Trajectory": "simulate", "simulate": "simulate"}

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
_FUNCTIONS = {"optimize": "search.study", "mfpt": "analysis.mfpt", **_NAMES}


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


class _Package(types.ModuleType):
    """``spinewalk.simulate`` is the function, not its module: importing the module
    spinewalk.simulate (which the import system records on the package) leaves it so."""

    def __setattr__(self, name: str, value) -> None:
        if not (name == "simulate" and isinstance(value, types.ModuleType)):
            super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


# The Gymnasium environment ``spinewalk/Walker-v0`` (``spinewalk.control.env``, the optional
# extra ``spinewalk[rl]``) is registered once gymnasium is imported: now if it is, else by a
# finder that sees gymnasium's import go by. Importing gymnasium here would cost ``import
# spinewalk`` (and the command line's start) about half a second.
GYM_ID = "spinewalk/Walker-v0"


def _register_gymnasium(gym) -> None:
    if GYM_ID not in gym.registry:
        gym.register(id=GYM_ID, entry_point="spinewalk.control.env:WalkerEnv")


class _GymnasiumFinder:
    """A meta-path finder that lets gymnasium load as usual and then registers the environment."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        import importlib.util

        spec = importlib.util.find_spec(name)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_and_register(module):
            exec_module(module)
            _register_gymnasium(module)

        loader.exec_module = exec_and_register
        return spec


if "gymnasium" in sys.modules:
    _register_gymnasium(sys.modules["gymnasium"])
elif not any(isinstance(f, _GymnasiumFinder) for f in sys.meta_path):
    sys.meta_path.insert(0, _GymnasiumFinder())


if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from .model.geometry import State, natural_lengths, rest_state
    from .model.outcomes import Cause, Outcome
    from .model.params import Actuation, Config, ParameterError, Run, Spine, Walker, load_toml, make_config
    from .model.presets import preset
    from .simulate import Trajectory, simulate

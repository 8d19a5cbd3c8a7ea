"""spinewalk: passive dynamic walking of a combined rimless wheel with a tensegrity spine.

One entry point for one run, :func:`simulate`, returning a :class:`Trajectory`; parameters are
the validated models :class:`Walker`, :class:`Spine` and :class:`Run` (docs/model.md's names).
"""

from .model.geometry import State, natural_lengths, rest_state
from .model.outcomes import Cause, Outcome
from .model.params import Config, ParameterError, Run, Spine, Walker, load_toml, make_config
from .simulate import Trajectory, simulate

__all__ = ["Cause", "Config", "Outcome", "ParameterError", "Run", "Spine", "State", "Trajectory",
           "Walker", "load_toml", "make_config", "natural_lengths", "rest_state", "simulate"]
__version__ = "0.1.0"

# Layers beyond the walker load on first use, so that `import spinewalk` (and the CLI) stays quick:
# ``sw.gait`` is ``spinewalk.analysis.gait``, ``sw.sweep`` is ``spinewalk.studies.sweep``, ...
_LAZY = {"sweep": "studies.sweep", "reproduce": "studies.reproduce", "gait": "analysis.gait",
         "modes": "analysis.modes", "basins": "analysis.basins", "figures": "plots.figures",
         "animation": "plots.animation", "dynamics": "model.dynamics", "impact": "model.impact",
         "geometry": "model.geometry", "params": "model.params"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return importlib.import_module(f".{_LAZY[name]}", __name__)
    raise AttributeError(f"module 'spinewalk' has no attribute '{name}'")

"""spinewalk: passive dynamic walking of a combined rimless wheel with a tensegrity spine.

One entry point for one run, :func:`simulate`, returning a :class:`Trajectory`; parameters are
the validated models :class:`Walker`, :class:`Spine` and :class:`Run` (MODEL.md's names).
"""

from .geometry import State, natural_lengths, rest_state
from .params import Config, ParameterError, Run, Spine, Walker, load_toml, make_config
from .simulate import Outcome, Trajectory, simulate

__all__ = ["Config", "Outcome", "ParameterError", "Run", "Spine", "State", "Trajectory",
           "Walker", "load_toml", "make_config", "natural_lengths", "rest_state", "simulate"]
__version__ = "0.1.0"

_STUDIES = ("sweep", "reproduce", "gait", "modes", "basins", "figures", "dynamics", "impact")


def __getattr__(name: str):
    # Study modules load on first use, so that `import spinewalk` (and the CLI) stays quick.
    if name in _STUDIES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'spinewalk' has no attribute '{name}'")

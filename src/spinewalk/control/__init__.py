"""Step-to-step feedback control of the walker and its Gymnasium environment (docs/model.md,
"Feedback controllers"; docs/how-to/control.md).

``stepper.Stepper`` advances a run a decision at a time; ``laws`` holds the feedback laws and the
run they drive; ``linear`` the closed loop's map, multipliers and the discrete LQR design;
``env`` the Gymnasium environment (gymnasium is imported there only). The names load on first
use (PEP 562), so that the environment does not load the gait analysis.
"""

import importlib

_NAMES = {"Stepper": "stepper", "CORRECTIONS": "stepper", "FeedbackLaw": "laws",
          "speed_law": "laws", "run_feedback": "laws", "ClosedLoop": "linear",
          "closed_loop": "linear", "lqr_law": "linear", "WalkerEnv": "env"}
__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_NAMES))

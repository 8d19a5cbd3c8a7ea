"""Functions of the state: energy, cable tensions, ground reactions, accelerations (docs/model.md).

They wrap the compiled kernels for users and tests; the simulator calls the kernels directly.
"""

from __future__ import annotations

import numpy as np

from .. import _kernel as K
from .geometry import State
from .packing import pack
from .params import Config


def _kernel_args(state: State, config: Config) -> tuple[np.ndarray, K.Packed]:
    return state.reduced()[0], pack(config, state)


def energy(state: State, config: Config) -> dict[str, float]:
    """Kinetic, gravitational (absolute heights) and elastic energy, and their total [J]."""
    y, p = _kernel_args(state, config)
    kinetic, gravity, elastic = K.energy(y, p)
    return {"kinetic": kinetic, "gravity": gravity, "elastic": elastic,
            "total": kinetic + gravity + elastic}


def accelerations(state: State, config: Config) -> np.ndarray:
    """(ddtheta_r, ddgamma_r, ddtheta_f, ddgamma_f) in stance [rad/s^2] (paper Eq. 1)."""
    y, p = _kernel_args(state, config)
    return np.array(K.mechanics(y, p)[0])


def cable_tensions(state: State, config: Config) -> np.ndarray:
    """Tension of the four cables (top, front side, bottom, rear side) [N] (paper Eq. 14)."""
    y, p = _kernel_args(state, config)
    return np.array(K.mechanics(y, p)[1])


def ground_reactions(state: State, config: Config) -> np.ndarray:
    """[[normal, tangential] of the rear foot, [..] of the front foot] [N] (paper Eq. 6-7).

    Normal is along the slope normal (positive: the ground pushes), tangential downhill.
    """
    y, p = _kernel_args(state, config)
    acc, _, force_r, force_f, _ = K.mechanics(y, p)
    return np.array([K.ground_reaction(y, p, 0, np.array(acc), np.array(force_r)),
                     K.ground_reaction(y, p, 1, np.array(acc), np.array(force_f))])

"""Functions of the state: energy, actuator strokes, hinge torques, cable tensions, ground
reactions, accelerations (docs/model.md).

They wrap the compiled kernels for users and tests; the simulator calls the kernels directly.
Each takes the time ``t`` [s] (default 0) at which the controller's strokes are evaluated
(docs/model.md, "Actuated spine"; the ramp makes them 0 at t = 0 unless ``t_ramp = 0``);
:func:`cable_tensions` also takes strokes given directly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _kernel as K
from .geometry import State
from .packing import pack
from .params import Config


def _kernel_args(state: State, config: Config) -> tuple[np.ndarray, K.Packed]:
    return state.reduced()[0], pack(config, state)


def energy(state: State, config: Config, t: float = 0.0) -> dict[str, float]:
    """Kinetic, gravitational (absolute heights) and elastic energy, and their total [J]; the
    elastic energy uses the natural lengths l_n + u(t)."""
    y, p = _kernel_args(state, config)
    kinetic, gravity, elastic = K.energy(float(t), y, p)
    return {"kinetic": kinetic, "gravity": gravity, "elastic": elastic,
            "total": kinetic + gravity + elastic}


def accelerations(state: State, config: Config, t: float = 0.0) -> np.ndarray:
    """(ddtheta_r, ddgamma_r, ddtheta_f, ddgamma_f) in stance [rad/s^2] (paper Eq. 1)."""
    y, p = _kernel_args(state, config)
    return np.array(K.mechanics(float(t), y, p)[0])


def strokes(state: State, config: Config, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(u, du/dt): the controller's actuator strokes [m] and their rates [m/s] at time t, in
    cable order (top, front side, bottom, rear side)."""
    y, p = _kernel_args(state, config)
    u, du = K.strokes(float(t), y, p)
    return np.array(u), np.array(du)


def cable_tensions(state: State, config: Config, t: float = 0.0,
                   stroke: Sequence[float] | None = None,
                   stroke_rate: Sequence[float] | None = None) -> np.ndarray:
    """Tension of the four cables (top, front side, bottom, rear side) [N] (paper Eq. 14 with the
    actuated natural length l_n + u: F = k (D - l_n - u) + c (dD/dt - du/dt), clipped at 0 for
    tension-only cables).

    The strokes are the controller's at time ``t``, or ``stroke`` [m] and ``stroke_rate`` [m/s]
    (4 each, cable order; a missing one is 0) when either is given."""
    y, p = _kernel_args(state, config)
    if stroke is None and stroke_rate is None:
        return np.array(K.mechanics(float(t), y, p)[1])
    u = _four(stroke, "stroke")
    du = _four(stroke_rate, "stroke_rate")
    return np.array(K.mechanics_driven(float(t), y, p, u, du, (0.0, 0.0))[1])  # (no hinge in the tensions)


def actuator_powers(state: State, config: Config, t: float = 0.0) -> np.ndarray:
    """P_j = -F_j du_j/dt [W], the power each actuator puts into the walker at time t."""
    u, du = strokes(state, config, t)
    return -cable_tensions(state, config, t) * du


def hinge_torques(state: State, config: Config, t: float = 0.0) -> np.ndarray:
    """(tau_r, tau_f): the controller's hinge torques on the rods from their wheels [N m] at time
    t (docs/model.md, "Hinge torques")."""
    y, p = _kernel_args(state, config)
    return np.array(K.actuators(float(t), y, p)[2])


def hinge_powers(state: State, config: Config, t: float = 0.0) -> np.ndarray:
    """tau_i (dgamma_i/dt - dtheta_i/dt) [W], the power each hinge puts into the walker at time t
    (rear, front)."""
    rel = state.qdot[[3, 7]] - state.qdot[[2, 6]]
    return hinge_torques(state, config, t) * rel


def _four(values: Sequence[float] | None, name: str) -> tuple[float, float, float, float]:
    out = tuple(float(v) for v in (values if values is not None else (0.0,) * 4))
    if len(out) != 4:
        raise ValueError(f"{name} needs 4 values, one per cable (top, front side, bottom, rear "
                         f"side); got {len(out)}")
    return out


def ground_reactions(state: State, config: Config, t: float = 0.0) -> np.ndarray:
    """[[normal, tangential] of the rear foot, [..] of the front foot] [N] (paper Eq. 6-7).

    Normal is along the slope normal (positive: the ground pushes), tangential downhill.
    """
    y, p = _kernel_args(state, config)
    acc, _, force_r, force_f, _ = K.mechanics(float(t), y, p)
    return np.array([K.ground_reaction(y, p, 0, np.array(acc), np.array(force_r)),
                     K.ground_reaction(y, p, 1, np.array(acc), np.array(force_f))])

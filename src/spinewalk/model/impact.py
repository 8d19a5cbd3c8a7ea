"""Touchdown, fall and collapse guards and the impact reset map, one small function each.

A guard is a signed distance: the simulator locates where it crosses zero; the reset map says what
happens then (paper Eq. 16-21 with docs/model.md's corrected J_I).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _kernel as K
from .dynamics import _kernel_args
from .geometry import State
from .params import Config


def _guards(state: State, config: Config, t: float = 0.0) -> np.ndarray:
    y, p = _kernel_args(state, config)
    g = np.empty(K.N_GUARDS)
    K.guards(t, y, p, g)
    return g


def front_touchdown(state: State, config: Config) -> float:
    """theta_f - (phi + pi/N): the front wheel's next leg lands when this rises through 0 [rad]."""
    return float(_guards(state, config)[K.G_TOUCH_F])


def rear_touchdown(state: State, config: Config) -> float:
    """theta_r - (phi + pi/N): the rear wheel's next leg lands when this rises through 0 [rad]."""
    return float(_guards(state, config)[K.G_TOUCH_R])


def backward_touchdown(state: State, config: Config, wheel: int) -> float:
    """theta - (phi - pi/N) of ``wheel``: rolling back, the previous leg lands at 0 [rad]."""
    return float(_guards(state, config)[K.G_BACK_R + wheel])


def rod_clearance(state: State, config: Config, wheel: int) -> float:
    """Height of rod ``wheel``'s top above the ground line, along its normal [m]; 0 = fell."""
    return float(_guards(state, config)[K.G_FALL_R + wheel])


def spine_crossing(state: State, config: Config) -> np.ndarray:
    """The four collapse guards D (s_r - a), D (L - s_r), D (s_f - a), D (L - s_f) [m].

    s_r, s_f: distance from each hub to where the rod lines cross, D = sin(gamma_r - gamma_f).
    All positive while the rods cross between their cable points; the first to reach 0 = collapse.
    """
    return _guards(state, config)[K.G_COLLAPSE:K.G_COLLAPSE + 4].copy()


@dataclass(frozen=True)
class Impact:
    """What one impact did: the state after, and the checks docs/model.md asks to report."""

    state: State
    kinetic_energy_loss: float  # J
    old_foot_normal_velocity: float  # m/s, > 0: the old foot leaves the ground
    impulse_normal: float  # N s, > 0: the ground pushes on the new foot
    impulse_tangential: float  # N s


def impact_reset(state: State, config: Config, wheel: int, direction: int = 1) -> Impact:
    """Inelastic impact of ``wheel``'s landing leg (paper Eq. 16-21), re-based on the new foot.

    ``direction`` +1: forward touchdown (new leg at theta - 2 pi/N); -1: backward. Only that half
    takes the impulse; the other is unchanged.
    """
    if wheel not in (0, 1) or direction not in (1, -1):
        raise ValueError("wheel must be 0 (rear) or 1 (front) and direction +1 or -1")
    y, p = _kernel_args(state, config)
    record = np.empty(K.EV_COLS)
    K.impact_reset(y, p, wheel, direction, record)
    after = State.from_reduced(y, p.data[K.D_FEET:K.D_FEET + 4])
    return Impact(after, float(record[K.EV_KE_LOSS]), float(record[K.EV_OLD_FOOT_VN]),
                  float(record[K.EV_IMPULSE_N]), float(record[K.EV_IMPULSE_T]))

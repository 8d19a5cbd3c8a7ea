"""The Poincare section of the gait analysis: the front wheel's forward touchdown (docs/gait.md).

A state on the section is :class:`SectionState`: the seven free coordinates
:data:`SECTION_COORDS` (``theta_f = phi - pi/N`` is fixed there) and the **foot gap** (the distance
along the slope from the rear foot to the front foot). The gap is conserved by the return map
whenever both wheels step equally often (docs/model.md, a multiplier exactly 1), so it is a
*parameter* of a cycle, not a coordinate. The dynamics do not depend on where along the slope the
walker is, so the rear foot is put at the origin.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import _kernel as K
from ..model.geometry import State, along_slope
from ..model.params import Config, ParameterError

SECTION_COORDS = ("theta_r", "gamma_r", "gamma_f", "dtheta_r", "dgamma_r", "dtheta_f", "dgamma_f")
N_SECTION = len(SECTION_COORDS)
# Where the section coordinates sit in the kernels' reduced state y (docs: _kernel.layout);
# theta_f is the section's fixed coordinate.
Y_INDEX = (K.TH_R, K.GA_R, K.GA_F, K.DTH_R, K.DGA_R, K.DTH_F, K.DGA_F)


class GaitError(ParameterError):
    """A limit cycle or continuation that cannot be computed: the guess does not walk, the return
    map is undefined (the walker fails, or the wheels step unequally), or Newton does not converge.
    A ParameterError, so the command line reports it and exits with code 2.

    ``border`` is True when the map failed because the rear wheel's touchdown crossed the section
    further than the border rule reaches (``return_map.STANCE_EXTENSION``): the cycle itself goes
    on, described on the section with the gap one step length different.
    """

    def __init__(self, message: str, border: bool = False):
        super().__init__(message)
        self.border = border


# ---- section <-> state -------------------------------------------------------------------------


def section_state(z: Sequence[float], gap: float, config: Config) -> State:
    """The full state on the section: rear foot at the origin, front foot ``gap`` m down the
    slope, ``theta_f = phi - pi/N``, the seven free coordinates ``z`` (SECTION_COORDS)."""
    z = np.asarray(z, dtype=float)
    if z.shape != (N_SECTION,):
        raise ParameterError(f"a section state has {N_SECTION} coordinates "
                             f"({', '.join(SECTION_COORDS)}); got {z.size}")
    w = config.walker
    q = np.array([0.0, 0.0, z[0], z[1], gap * math.cos(w.phi), -gap * math.sin(w.phi),
                  w.phi - w.alpha0, z[2]])
    qd = np.array([0.0, 0.0, z[3], z[4], 0.0, 0.0, z[5], z[6]])
    return State(q, qd)


def section_of(state: State, config: Config) -> tuple[np.ndarray, float]:
    """(z, gap) of a state on the section (``theta_f = phi - pi/N``, e.g. right after a front
    touchdown). Raises ParameterError for a state off the section."""
    w = config.walker
    if abs(state.q[6] - (w.phi - w.alpha0)) > 1e-9:
        raise ParameterError(f"state is not on the section: theta_f = {state.q[6]:.12g}, the "
                             f"section has theta_f = phi - pi/N = {w.phi - w.alpha0:.12g}")
    q, qd = state.q, state.qdot
    gap = along_slope(q[4] - q[0], q[5] - q[1], w.phi)
    return np.array([q[2], q[3], q[7], qd[2], qd[3], qd[6], qd[7]]), float(gap)


def rest_gap(config: Config) -> float:
    """Foot gap of the paper's start state (Eq. 22) along the slope, 2 d sin(alpha/2) [m]."""
    return 2 * config.d * math.sin(math.radians(config.spine.alpha) / 2)


def gap_in_steps(gap: float, config: Config) -> float:
    """(gap - rest gap) / step length: an integer for cycles reached from the rest shape."""
    return (gap - rest_gap(config)) / config.walker.step_length



@dataclass(frozen=True)
class SectionState:
    """A point of the section: the free coordinates ``z`` (SECTION_COORDS) and the foot gap [m]."""

    z: np.ndarray
    gap_m: float

    def __post_init__(self):
        z = np.asarray(self.z, dtype=float)
        if z.shape != (N_SECTION,):
            raise ParameterError(f"a section state has {N_SECTION} coordinates "
                                 f"({', '.join(SECTION_COORDS)}); got {z.size}")
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "gap_m", float(self.gap_m))

    def __getattr__(self, name: str) -> float:
        if name in SECTION_COORDS:
            return float(self.z[SECTION_COORDS.index(name)])
        raise AttributeError(name)

    def state(self, config: Config) -> State:
        """The full state (see :func:`section_state`)."""
        return section_state(self.z, self.gap_m, config)

    @classmethod
    def of(cls, state: State, config: Config) -> SectionState:
        return cls(*section_of(state, config))

    @classmethod
    def from_reduced(cls, y: np.ndarray, feet: np.ndarray, config: Config) -> SectionState:
        """From the kernels' reduced state y and stance feet (x_r, z_r, x_f, z_f)."""
        phi = config.walker.phi
        gap = along_slope(feet[2] - feet[0], feet[3] - feet[1], phi)
        return cls(np.asarray(y)[list(Y_INDEX)].copy(), float(gap))

    def named(self) -> dict[str, float]:
        return {**dict(zip(SECTION_COORDS, map(float, self.z))), "gap_m": self.gap_m}

"""Step-to-step feedback laws and the run they drive (docs/model.md, "Feedback controllers").

At each front touchdown n a law reads the section state ``z_n`` (the seven coordinates of
``analysis.section.SECTION_COORDS``), the controller's memory ``m_n`` (the corrections the strokes
reached at that touchdown) and the last step's speed ``v_n = lambda / tau_n`` (the step length
``lambda = 2 R sin(pi/N)`` over the last front step's period), and sets the next step's corrections

    m_{n+1} = D m_n - K (z_n - z_ref) + k_v (v_ref - v_n),

clipped to ``+-bound``. The speed law is ``D = I, K = 0`` (A_{n+1} = A_n + k_v (v* - v_n)); a
linear state feedback ``D = -K_m``, ``k_v = 0`` (:func:`spinewalk.control.linear.lqr_law`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import _kernel as K
from ..analysis.section import N_SECTION, Y_INDEX
from ..model.geometry import State
from ..model.params import Config, ParameterError
from ..simulate import Trajectory
from .stepper import Stepper, check_corrections


@dataclass(frozen=True)
class FeedbackLaw:
    """``m_{n+1} = D m_n - K (z_n - z_ref) + k_v (v_ref - v_n)`` on the corrections ``names``
    (:data:`spinewalk.control.stepper.CORRECTIONS`: ``A_bottom`` [m], ``T_rear`` [N m],
    ``psi_top`` [rad], ...), each clipped to ``+-bound``. Shapes: K (nu, 7), D (nu, nu), k_v (nu,),
    z_ref (7,), bound (nu,)."""

    names: tuple[str, ...]
    K: np.ndarray
    D: np.ndarray
    k_v: np.ndarray
    z_ref: np.ndarray = field(default_factory=lambda: np.zeros(N_SECTION))
    v_ref: float = 0.0
    bound: np.ndarray | None = None

    def __post_init__(self):
        nu = len(self.names)
        if nu == 0:
            raise ParameterError("a feedback law needs at least one correction")
        for name, shape in (("K", (nu, N_SECTION)), ("D", (nu, nu)), ("k_v", (nu,)),
                            ("z_ref", (N_SECTION,))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ParameterError(f"feedback law: {name} must be finite of shape {shape}; "
                                     f"got {value.shape}")
            object.__setattr__(self, name, value)
        bound = np.full(nu, np.inf) if self.bound is None else np.asarray(self.bound, dtype=float)
        if bound.shape != (nu,) or not np.all(bound > 0):
            raise ParameterError("feedback law: bound must be > 0, one per correction")
        object.__setattr__(self, "bound", bound)
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def uses_speed(self) -> bool:
        return bool(np.any(self.k_v != 0))

    def update(self, z: np.ndarray, m: np.ndarray, v: float) -> np.ndarray:
        """The next step's corrections from the section state ``z``, the memory ``m`` and the
        last step's speed ``v`` [m/s] (NaN: none yet, the speed term is left out)."""
        out = self.D @ m - self.K @ (np.asarray(z) - self.z_ref)
        if self.uses_speed and not math.isnan(v):
            out = out + self.k_v * (self.v_ref - v)
        return np.clip(out, -self.bound, self.bound)


def speed_law(names: Sequence[str] | str, gain: Sequence[float] | float, v_ref: float,
              bound: Sequence[float] | float | None = None) -> FeedbackLaw:
    """The proportional law on the speed error: ``A_{n+1} = A_n + gain (v_ref - v_n)`` for each
    correction in ``names`` (gain in the correction's unit per m/s)."""
    names = (names,) if isinstance(names, str) else tuple(names)
    nu = len(names)
    gain = np.broadcast_to(np.asarray(gain, dtype=float), (nu,)).copy()
    b = None if bound is None else np.broadcast_to(np.asarray(bound, dtype=float), (nu,)).copy()
    return FeedbackLaw(names, np.zeros((nu, N_SECTION)), np.eye(nu), gain, v_ref=float(v_ref),
                       bound=b)


def section_coords(y: np.ndarray) -> np.ndarray:
    """The section coordinates (SECTION_COORDS) of a state y right after a front touchdown."""
    return np.asarray(y)[list(Y_INDEX)].copy()


def run_feedback(config: Config, law: FeedbackLaw, start: State | None = None, *,
                 samples: bool = True, max_front_steps: int | None = None) -> Trajectory:
    """A run of ``config`` (phase controller) for ``config.run.t_end`` seconds with ``law``
    deciding at every front touchdown; returns its :class:`Trajectory` (summary, events, time
    series as for ``spinewalk.simulate``). With a law whose gains are all 0 the run is the
    open-loop one to the bit. ``max_front_steps`` ends it after that many front steps."""
    slots = np.array(check_corrections(config, law.names))
    stepper = Stepper(config, start, samples=samples)
    memory = np.zeros(K.N_FB)
    while not stepper.done:
        seg = stepper.advance()
        if not seg.stepped or stepper.done:
            continue
        if max_front_steps is not None and stepper.n_front_steps >= max_front_steps:
            break
        v = config.walker.step_length / stepper.last_period_s
        m_next = law.update(section_coords(stepper.y), memory[slots], v)
        memory = stepper.target
        memory[slots] = m_next
        stepper.set_target(memory)
    return stepper.trajectory()

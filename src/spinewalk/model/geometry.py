"""Rest shape of the spine, natural lengths, the start state (paper Eq. 22-23) and body points."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _kernel as K
from .params import Config, ParameterError, check_strokes, parse_point

COORDS = ("x_r", "z_r", "theta_r", "gamma_r", "x_f", "z_f", "theta_f", "gamma_f")
RATES = tuple("d" + c for c in COORDS)
WHEELS = ("rear", "front")
CABLES = K.CABLE_NAMES

# A start state's feet must lie on the ground line and be at rest to this accuracy [m, m/s].
ON_GROUND_TOL = 1e-9
# A start leg may lie this far outside the stance range [rad]: states taken right at a touchdown
# (from events or a Poincare section) sit on its border up to rounding.
STANCE_RANGE_TOL = 1e-12


def along_slope(dx, dz, phi: float):
    """Component along the slope (downhill, +x rotated by phi) of a displacement (dx, dz) [m]:
    dx cos(phi) - dz sin(phi). Works on floats and arrays."""
    return dx * math.cos(phi) - dz * math.sin(phi)


@dataclass(frozen=True)
class State:
    """Generalized coordinates q and rates qdot in the paper's order (COORDS), SI units."""

    q: np.ndarray
    qdot: np.ndarray

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float).reshape(-1)
        qd = np.asarray(self.qdot, dtype=float).reshape(-1)
        if q.shape != (8,) or qd.shape != (8,):
            raise ParameterError(f"a state has 8 coordinates and 8 rates ({', '.join(COORDS)}); "
                                 f"got {q.size} and {qd.size}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ParameterError("a state must be finite (no NaN or inf)")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qdot", qd)

    @classmethod
    def from_reduced(cls, y: np.ndarray, feet: np.ndarray) -> State:
        """From the kernels' reduced state (angles, rates) and the feet (x_r, z_r, x_f, z_f)."""
        q = np.array([feet[0], feet[1], y[0], y[1], feet[2], feet[3], y[2], y[3]])
        qd = np.array([0.0, 0.0, y[4], y[5], 0.0, 0.0, y[6], y[7]])
        return cls(q, qd)

    def reduced(self) -> tuple[np.ndarray, np.ndarray]:
        """(y, feet) for the kernels; the damping quadrature starts at 0."""
        q, qd = self.q, self.qdot
        y = np.array([q[2], q[3], q[6], q[7], qd[2], qd[3], qd[6], qd[7], 0.0])
        return y, np.array([q[0], q[1], q[4], q[5]])

    def as_dict(self) -> dict[str, float]:
        return {**dict(zip(COORDS, map(float, self.q))), **dict(zip(RATES, map(float, self.qdot)))}


def natural_lengths(config: Config) -> np.ndarray:
    """The cables' natural lengths, in cable order (top, front side, bottom, rear side): their
    lengths in the rest shape (``natural_length = "rest_shape"``, the default), or the lengths
    that hold the rods in static balance at the start (``"balance"``), shortened by ``prestress``
    either way (:func:`start_tensions`, docs/model.md, Spine)."""
    shape = rest_shape_lengths(config)
    s = config.spine
    if s.natural_length == "rest_shape" and s.prestress == 0:
        return shape
    what = "natural_length = balance" if s.natural_length == "balance" else "prestress"
    k = np.array([law.k for law in s.laws])
    if np.any(k <= 0):
        j = int(np.argmin(k))
        raise ParameterError(f"{what} needs stretchy cables (k > 0): with k = 0 no natural "
                             f"length gives a tension at the start (the {CABLES[j]} cable)")
    lengths = shape - start_tensions(config) / k
    if np.any(lengths <= 0):
        j = int(np.argmin(lengths))
        raise ParameterError(f"{what}: the {CABLES[j]} cable would need a natural length of "
                             f"{lengths[j]:.4g} m (<= 0); use a stiffer cable (k) or less "
                             f"prestress")
    check_strokes(config, lengths)
    return lengths


def _unit_cable_loads(config: Config) -> tuple[np.ndarray, np.ndarray]:
    """At the start state (Eq. 22): what a unit tension in each cable does to the rods.

    Returns (torque, force): ``torque[i, j]``, the moment about rod i's hub (rear 0, front 1;
    positive as gamma grows) of cable j's pull on rod i, and ``force[i, :, j]``, the net force
    (x, z) of that pull on rod i."""
    state = rest_state(config)
    ends = cable_endpoints(state, config)  # (cable, P/Q, xz)
    hub = hubs(state, config)
    # Which rod each end lies on: top T_f->T_r, front side T_r->A_f, bottom A_f->A_r,
    # rear side A_r->T_f.
    rod_of = ((1, 0), (0, 1), (1, 0), (0, 1))
    torque = np.zeros((2, 4))
    force = np.zeros((2, 2, 4))
    for j in range(4):
        p, q = ends[j]
        u = (q - p) / np.linalg.norm(q - p)  # a tension pulls P along +u and Q along -u
        for end, pull in ((0, u), (1, -u)):
            i = rod_of[j][end]
            r = ends[j][end] - hub[i]
            # gamma is measured from the vertical toward +x: a moment that grows gamma is
            # clockwise in (x, z), i.e. r_z F_x - r_x F_z.
            torque[i, j] += r[1] * pull[0] - r[0] * pull[1]
            force[i, :, j] += pull
    return torque, force


def self_stress(config: Config) -> np.ndarray:
    """The spine's self-stress at the start: cable tensions, scaled to a largest of 1, that put
    neither a moment nor a net force on either rod (the rods carry it as compression)."""
    return _self_stress(*_unit_cable_loads(config))


def _self_stress(torque: np.ndarray, force: np.ndarray) -> np.ndarray:
    """:func:`self_stress` from the unit cable loads: the null vector of the 6 x 4 load matrix."""
    vt = np.linalg.svd(np.vstack([torque, force.reshape(4, 4)]))[2]
    mode = vt[-1]
    return mode / mode[np.argmax(np.abs(mode))]


def start_tensions(config: Config) -> np.ndarray:
    """The cable tensions at the start (Eq. 22, all rates zero) that the natural lengths are made
    for (docs/model.md, Spine): ``prestress`` times the :func:`self_stress`, plus, with
    ``natural_length = "balance"``, the tensions that hold both rods still against gravity.

    The rods' two moment balances about their hubs, ``m_l g l_c sin(gamma_i) + sum_j
    torque_ij T_j = 0``, leave two of the four tensions free. One free direction is the
    self-stress, which changes no force on any body; the balancing part is the smallest such
    tension vector (least norm, so orthogonal to the self-stress), and ``prestress`` [N] sets how
    much self-stress is added: the tension of its most tensioned cable."""
    torque, force = _unit_cable_loads(config)
    tension = config.spine.prestress * _self_stress(torque, force)
    if config.spine.natural_length == "balance":
        w = config.walker
        gamma = rest_state(config).q[[3, 7]]
        gravity = np.array([b.m_l * w.g * b.l_c for b in w.bodies]) * np.sin(gamma)
        balance, *_ = np.linalg.lstsq(torque, -gravity, rcond=None)
        tension = tension + balance
    return tension


def rest_shape_lengths(config: Config) -> np.ndarray:
    """Cable lengths in the rest shape (docs/model.md, Spine), in cable order: top, front side,
    bottom, rear side."""
    return np.array(config.rest_shape_lengths())


def rest_state(config: Config, rate: float = 2.0) -> State:
    """Paper Eq. 22: both feet on the ground, legs vertical, spine in its rest shape, both wheels
    turning at ``rate`` rad/s (2 in the paper)."""
    phi = config.walker.phi
    half = math.radians(config.spine.alpha) / 2
    d = config.d
    q = np.array([0.0, 0.0, 0.0, phi + half,
                  2 * d * math.cos(phi) * math.sin(half), -2 * d * math.sin(phi) * math.sin(half),
                  0.0, phi - half])
    qd = np.zeros(8)
    qd[2] = qd[6] = rate
    return State(q, qd)


def check_start(state: State, config: Config) -> None:
    """A start state must be a stance state: feet on the ground, at rest, legs in stance range."""
    w = config.walker
    sp, cp = math.sin(w.phi), math.cos(w.phi)
    for i, wheel in enumerate(WHEELS):
        x, z = state.q[4 * i], state.q[4 * i + 1]
        if abs(x * sp + z * cp) > ON_GROUND_TOL * max(1.0, abs(x), abs(z)):
            raise ParameterError(f"the {wheel} foot ({x:g}, {z:g}) is not on the ground line "
                                 f"z = -x tan(phi)")
        if abs(state.qdot[4 * i]) > ON_GROUND_TOL or abs(state.qdot[4 * i + 1]) > ON_GROUND_TOL:
            raise ParameterError(f"the {wheel} stance foot must be at rest (dx = dz = 0)")
        theta = state.q[4 * i + 2]
        lo, hi = w.phi - w.alpha0, w.phi + w.alpha0
        if not lo - STANCE_RANGE_TOL <= theta <= hi + STANCE_RANGE_TOL:
            raise ParameterError(f"theta_{wheel[0]} = {theta:g} rad is outside the stance range "
                                 f"[phi - pi/N, phi + pi/N] = [{lo:g}, {hi:g}]")


def hubs(state: State, config: Config) -> np.ndarray:
    """Hub positions [[x_r, z_r], [x_f, z_f]] (docs/model.md, Frame and bodies)."""
    R = config.walker.R
    q = state.q
    return np.array([[q[0] + R * math.sin(q[2]), q[1] + R * math.cos(q[2])],
                     [q[4] + R * math.sin(q[6]), q[5] + R * math.cos(q[6])]])


def rod_point(state: State, config: Config, wheel: int, s: float) -> np.ndarray:
    """The point at distance s [m] along upper body ``wheel`` (0 rear, 1 front)."""
    h = hubs(state, config)[wheel]
    gamma = state.q[4 * wheel + 3]
    return h + s * np.array([math.sin(gamma), math.cos(gamma)])


def cable_endpoints(state: State, config: Config) -> np.ndarray:
    """(4, 2, 2): the two end points of each cable (top, front side, bottom, rear side)."""
    L, a = config.walker.L, config.spine.a
    Tr, Ar = rod_point(state, config, 0, L), rod_point(state, config, 0, a)
    Tf, Af = rod_point(state, config, 1, L), rod_point(state, config, 1, a)
    return np.array([[Tf, Tr], [Tr, Af], [Af, Ar], [Ar, Tf]])


def cable_lengths(state: State, config: Config) -> np.ndarray:
    ends = cable_endpoints(state, config)
    return np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)


def extra_cable_ends(config: Config) -> list[tuple[tuple[int, float], tuple[int, float]]]:
    """Each extra cable's two ends as (half, s): the rod (0 rear, 1 front) and the distance [m]
    along it from its hub (``params.parse_point``)."""
    L, a = config.walker.L, config.spine.a
    return [(parse_point(c.from_, L, a), parse_point(c.to, L, a))
            for c in config.spine.extra_cable]


def extra_cable_points(state: State, config: Config) -> np.ndarray:
    """(n, 2, 2): the two end points of each extra cable at ``state``."""
    ends = extra_cable_ends(config)
    return np.array([[rod_point(state, config, h, s) for h, s in pair] for pair in ends]
                    ).reshape(len(ends), 2, 2)


def extra_cable_lengths(config: Config, state: State | None = None) -> np.ndarray:
    """The extra cables' lengths [m] at ``state`` (default: the start state, paper Eq. 22)."""
    ends = extra_cable_points(rest_state(config) if state is None else state, config)
    return np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)


def extra_cable_records(config: Config) -> np.ndarray:
    """The extra cables' records for the kernels' model vector (layout ``EX_*``), one row each:
    ends, resolved law (the shared k, c, cable where unset), natural length (its length at the
    start state where unset) and stroke amplitude and phase."""
    s = config.spine
    out = np.zeros((len(s.extra_cable), K.EXTRA_SIZE))
    lengths = extra_cable_lengths(config)
    for i, (cable, law, ((hp, sp), (hq, sq))) in enumerate(zip(s.extra_cable, s.extra_laws,
                                                               extra_cable_ends(config))):
        row = out[i]
        row[K.EX_HALF_P], row[K.EX_S_P], row[K.EX_HALF_Q], row[K.EX_S_Q] = hp, sp, hq, sq
        row[K.EX_K], row[K.EX_C] = law.k, law.c
        row[K.EX_LAW] = K.CABLE_TENSION_ONLY if law.law == "tension_only" else K.CABLE_LINEAR
        row[K.EX_LN] = lengths[i] if cable.natural_length is None else cable.natural_length
        row[K.EX_A], row[K.EX_PSI] = cable.A, cable.psi
        row[K.EX_SIN_PSI], row[K.EX_COS_PSI] = np.sin(cable.psi), np.cos(cable.psi)
    return out

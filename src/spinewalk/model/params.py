"""What a walker is: validated parameters of the walker, the spine, its actuators and the run
(docs/model.md).

Each symbol of docs/model.md is a field with its unit, default and source in its description. The names
are the same in Python, in TOML files and on the command line (``--set NAME=VALUE``). Bad input
raises :class:`ParameterError` (a ``ValueError``) naming the field and its allowed range.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_serializer,
    field_validator,
    model_validator,
)


class ParameterError(ValueError):
    """A parameter, a configuration file or a start state that spinewalk cannot run."""


_STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)


class _Checked(BaseModel):
    """A pydantic model whose construction raises ParameterError (never a raw ValidationError)
    naming the field, its allowed range, or the closest known name of a misspelt one."""

    def __init__(self, **data: Any) -> None:
        for name, value in data.items():
            # pydantic reads true as 1.0 for a float field: `m = true` is a mistake, not 1 kg.
            info = type(self).model_fields.get(name)
            if isinstance(value, bool) and info is not None and _numeric(info.annotation):
                raise ParameterError(f"invalid '{name}' = {str(value).lower()}: expected a "
                                     f"number, got a boolean; allowed: {_allowed(name)}")
        try:
            super().__init__(**data)
        except ValidationError as err:
            raise ParameterError(_explain(err, type(self))) from None


def _numeric(annotation: Any) -> bool:
    """Whether a field holds a number (``float``, ``int``, ``float | None``)."""
    kinds = set(typing.get_args(annotation) or (annotation,)) - {type(None)}
    return bool(kinds) and kinds <= {int, float}


HALF_KEYS = ("rear", "front")  # the two halves, in the kernel's order (REAR, FRONT)
BODY_KEYS = ("m", "I", "m_l", "l_c", "I_l")  # a half's bodies; per half as NAME_rear, NAME_front
_BODY_UNITS = {"m": ("hub mass", "kg"), "I": ("hub inertia about the hub", "kg m^2"),
               "m_l": ("rod mass", "kg"), "l_c": ("hub to rod centre of mass", "m"),
               "I_l": ("rod inertia about its centre of mass", "kg m^2")}


class Body(typing.NamedTuple):
    """One half's bodies, resolved (docs/model.md, General spine): hub mass m [kg], hub inertia
    I [kg m^2], rod mass m_l [kg], hub to rod centre of mass l_c [m], rod inertia I_l [kg m^2]."""

    m: float
    I: float
    m_l: float
    l_c: float
    I_l: float


def _body_field(name: str, half: str) -> Any:
    what, unit = _BODY_UNITS[name]
    default = {"I_l": f"m_l_{half} L^2 / 12 unless I_l is set"}.get(name, f"the shared {name}")
    bound = {"gt": 0} if name in ("m", "m_l") else {"ge": 0}
    return Field(None, **bound, description=f"{what} of the {half} wheel's half [{unit}]; "
                 f"default {default} (the {half} wheel's, not the {half} cable's: "
                 f"docs/model.md, General spine)")


class Walker(_Checked):
    """The two halves: rimless wheel (hub, legs) plus upper-body rod, and the slope. The halves
    share their values unless a per-wheel one (``m_front``, ``I_l_rear`` ...) is set."""

    model_config = _STRICT

    m: float = Field(0.5, gt=0, description="hub mass of each rimless wheel [kg] (Table I)")
    I: float = Field(0.0625, ge=0, description="hub inertia about the hub [kg m^2] (Table I)")
    R: float = Field(0.5, gt=0, description="leg length [m] (Table I)")
    L: float = Field(1.5, gt=0, description="upper-body rod length [m] (Table I)")
    m_l: float = Field(0.5, gt=0, description="rod mass [kg] (docs/model.md: leg/spine mass ratio 1)")
    l_c: float | None = Field(None, ge=0, description="hub to rod centre of mass [m]; default L/2")
    I_l: float | None = Field(None, ge=0, description="rod inertia about its centre of mass "
                              "[kg m^2]; default m_l L^2 / 12 (uniform rod)")
    N: int = Field(8, ge=3, description="legs per wheel (docs/model.md; 4 or 6 cannot walk at phi=0.1)")
    g: float = Field(9.81, gt=0, description="gravity [m/s^2] (Table I)")
    phi: float = Field(0.1, gt=-math.pi / 2, lt=math.pi / 2, description="slope angle [rad] "
                       "(Table I), downhill is +x")
    m_rear: float | None = _body_field("m", "rear")
    m_front: float | None = _body_field("m", "front")
    I_rear: float | None = _body_field("I", "rear")
    I_front: float | None = _body_field("I", "front")
    m_l_rear: float | None = _body_field("m_l", "rear")
    m_l_front: float | None = _body_field("m_l", "front")
    l_c_rear: float | None = _body_field("l_c", "rear")
    l_c_front: float | None = _body_field("l_c", "front")
    I_l_rear: float | None = _body_field("I_l", "rear")
    I_l_front: float | None = _body_field("I_l", "front")

    @model_validator(mode="after")
    def _rod(self) -> Walker:
        try:
            return self._check_rods()
        except OverflowError:  # m_l l_c^2 or m_l L^2 beyond a float's range
            raise ValueError(f"invalid 'L' = {self.L:g} (m_l = {self.m_l:g}): the rod's inertia "
                             f"m_l l_c^2 + I_l overflows a float; give a smaller rod") from None

    def _check_rods(self) -> Walker:
        if self.l_c is not None and self.l_c > self.L:
            raise ValueError(f"l_c must lie on the rod, 0 <= l_c <= L = {self.L}; got {self.l_c}")
        if self.m_l * self.lc ** 2 + self.Il <= 0:
            # (with the derived l_c, I_l: a tiny L underflows m_l l_c^2 + I_l to 0 too)
            raise ValueError(f"the rod needs inertia about the hub: I_l > 0 when l_c = 0 "
                             f"(m_l l_c^2 + I_l > 0); got L = {self.L:g}, l_c = {self.lc:g}, "
                             f"I_l = {self.Il:g}, m_l = {self.m_l:g}")
        for half in range(2):
            side = HALF_KEYS[half]
            b = self.body(half)
            if b.l_c > self.L:
                raise ValueError(f"invalid 'l_c_{side}' = {b.l_c:g}: the centre of mass must lie "
                                 f"on the rod, 0 <= l_c_{side} <= L = {self.L:g}")
            if b.m_l * b.l_c ** 2 + b.I_l <= 0:
                raise ValueError(f"the {side} rod needs inertia about the hub: "
                                 f"m_l_{side} l_c_{side}^2 + I_l_{side} > 0; got "
                                 f"l_c_{side} = {b.l_c:g}, I_l_{side} = {b.I_l:g}")
        return self

    def body(self, half: int) -> Body:
        """Half ``half``'s bodies (0 rear, 1 front), each per-wheel value or its default: the
        shared one, ``I_l_SIDE`` m_l_SIDE L^2 / 12 unless the shared ``I_l`` is set."""
        side = HALF_KEYS[half]

        def pick(name: str, shared: float) -> float:
            value = getattr(self, f"{name}_{side}")
            return shared if value is None else value

        m_l = pick("m_l", self.m_l)
        I_l = pick("I_l", self.Il if self.I_l is not None else m_l * self.L ** 2 / 12)
        return Body(pick("m", self.m), pick("I", self.I), m_l, pick("l_c", self.lc), I_l)

    @property
    def bodies(self) -> tuple[Body, Body]:
        """(rear, front) bodies (:meth:`body`)."""
        return self.body(0), self.body(1)

    @property
    def total_mass(self) -> float:
        """Mass of the walker, sum over the halves of m + m_l [kg] (the cost of transport's M)."""
        return sum(b.m + b.m_l for b in self.bodies)

    @property
    def symmetric(self) -> bool:
        """Whether the two halves have the same bodies."""
        return self.body(0) == self.body(1)

    @property
    def lc(self) -> float:
        """Hub to rod centre of mass [m] (``l_c``, or L/2 when unset)."""
        return self.L / 2 if self.l_c is None else self.l_c

    @property
    def Il(self) -> float:
        """Rod inertia about its centre of mass [kg m^2] (``I_l``, or m_l L^2/12 when unset)."""
        return self.m_l * self.L ** 2 / 12 if self.I_l is None else self.I_l

    @property
    def alpha0(self) -> float:
        """Half the inter-leg angle, pi / N [rad]."""
        return math.pi / self.N

    @property
    def step_length(self) -> float:
        """Foot advance per step, 2 R sin(alpha0) [m]."""
        return 2 * self.R * math.sin(self.alpha0)


CABLE_KEYS = ("top", "front", "bottom", "rear")  # cable order: top, front side, bottom, rear side
_CABLE_ENDS = {"top": "T_f-T_r", "front": "T_r-A_f", "bottom": "A_f-A_r", "rear": "A_r-T_f"}
CableLaw = Literal["linear", "tension_only"]


class Law(typing.NamedTuple):
    """One cable's force law, resolved: stiffness k [N/m], damping c [N s/m], law."""

    k: float
    c: float
    law: str


def _law_field(name: str, cable: str) -> Any:
    what = {"k": "stiffness [N/m]", "c": "damping [N s/m]",
            "cable": "force law, linear or tension_only"}[name]
    bound = {} if name == "cable" else {"ge": 0}
    return Field(None, **bound, description=f"{what} of the {cable} cable {_CABLE_ENDS[cable]} "
                 f"(the {cable} cable's, not the {cable} wheel's); default the shared {name}")


class ExtraCable(_Checked):
    """One extra cable between two named points of the rods (docs/model.md, General spine):
    ``WHEEL:POINT`` with WHEEL rear or front and POINT H (the hub), A, T or a distance s [m]
    along that rod from its hub (0 <= s <= L). Its law defaults to the spine's shared one; a
    nonzero stroke amplitude ``A`` drives it as the actuators drive the four cables (the same
    controller, clock and ramp: docs/model.md, "Actuated spine")."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False,
                              populate_by_name=True, validate_default=True)

    from_: str = Field(alias="from", min_length=1, max_length=64,
                       description="one end, WHEEL:POINT (rear:H, front:A, rear:T, front:0.75)")
    to: str = Field(min_length=1, max_length=64, description="the other end, WHEEL:POINT")
    k: float | None = Field(None, ge=0, description="stiffness [N/m]; default the shared k")
    c: float | None = Field(None, ge=0, description="damping [N s/m]; default the shared c")
    law: CableLaw | None = Field(None, description="linear or tension_only; default the "
                                 "shared cable")
    natural_length: float | None = Field(None, gt=0, description="natural length [m]; default "
                                         "its length at the start state (paper Eq. 22)")
    A: float = Field(0.0, description="stroke amplitude [m] under the actuators' controller "
                     "(u = A sin(2 pi f t + psi) or A sin(2 pi s + psi)); |A| < its natural "
                     "length; 0: passive")
    psi: float = Field(0.0, description="stroke phase [rad]")

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ParameterError as err:
            raise ParameterError(f"extra cable {data.get('from', data.get('from_', '?'))!s:.64}"
                                 f" - {data.get('to', '?')!s:.64}: {err}") from None


def extra_cables_from_text(text: str) -> list[dict[str, Any]]:
    """Extra cables from one line of text (``--set extra_cable=...``, the explorer's field):
    records separated by ``;``, each ``FROM TO`` then optional ``KEY=VALUE`` words, e.g.
    ``rear:H front:H k=300; rear:T front:0.75 law=tension_only``. An empty text: none."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        words = part.split()
        ends = [w for w in words if "=" not in w]
        if len(ends) != 2:
            raise ParameterError(f"invalid 'extra_cable' record '{part}': expected FROM TO "
                                 f"[k=.. c=.. law=.. natural_length=.. A=.. psi=..], e.g. "
                                 f"rear:H front:H k=300")
        record: dict[str, Any] = {"from": ends[0], "to": ends[1]}
        for word in words:
            if "=" in word:
                key, _, value = word.partition("=")
                record[key] = parse_value(value)
        out.append(record)
    return out


def extra_cables_text(cables: Sequence[Any]) -> str:
    """The text :func:`extra_cables_from_text` reads, for records or ExtraCables."""
    parts = []
    for cable in cables:
        record = (cable.model_dump(by_alias=True, exclude_defaults=True)
                  if isinstance(cable, BaseModel) else dict(cable))
        words = [str(record.pop("from")), str(record.pop("to"))]
        words += [f"{k}={v}" for k, v in record.items() if v is not None]
        parts.append(" ".join(words))
    return "; ".join(parts)


class Spine(_Checked):
    """The tensegrity spine: rest shape of the X (paper Eq. 23) and the four cables, which share
    their force law unless a per-cable one (``k_top``, ``c_rear``, ``cable_bottom`` ...) is set."""

    model_config = _STRICT

    alpha: float = Field(150.0, gt=0, lt=180, description="angle between the rods in the rest "
                         "shape [deg] (paper's best point, Fig. 6)")
    kappa: float = Field(0.8, gt=0, lt=1, description="d / L, where the rods cross (Eq. 23)")
    a: float = Field(0.0, ge=0, description="hub to lower cable point A on each rod [m]")
    k: float = Field(500.0, ge=0, description="cable stiffness [N/m] (Table I, printed N m)")
    c: float = Field(5.0, ge=0, description="cable damping [N s/m] (Table I)")
    cable: Literal["linear", "tension_only"] = Field(
        "linear", description="linear (the paper's, can push) or tension_only (slack cables)")
    natural_length: Literal["rest_shape", "balance"] = Field(
        "rest_shape", description="the cables' natural lengths: their lengths in the rest shape, "
        "or the lengths whose tensions hold the rods still against gravity at the start "
        "(the paper's 'balance state' read as a static balance; docs/model.md, Spine)")
    prestress: float = Field(0.0, description="self-stress of the spine at the start, the "
                             "tension of its most tensioned cable [N]; added to the balancing "
                             "tensions with natural_length = balance (docs/model.md, Spine)")
    k_top: float | None = _law_field("k", "top")
    k_front: float | None = _law_field("k", "front")
    k_bottom: float | None = _law_field("k", "bottom")
    k_rear: float | None = _law_field("k", "rear")
    c_top: float | None = _law_field("c", "top")
    c_front: float | None = _law_field("c", "front")
    c_bottom: float | None = _law_field("c", "bottom")
    c_rear: float | None = _law_field("c", "rear")
    cable_top: CableLaw | None = _law_field("cable", "top")
    cable_front: CableLaw | None = _law_field("cable", "front")
    cable_bottom: CableLaw | None = _law_field("cable", "bottom")
    cable_rear: CableLaw | None = _law_field("cable", "rear")
    extra_cable: tuple[ExtraCable, ...] = Field(
        (), max_length=1000, description="extra cables between named points, each a record "
        "with from, to (WHEEL:POINT: rear:H, front:A, rear:T or front:0.75, metres from the "
        "hub) and optional k, c, law, natural_length, and the stroke amplitude A (metres) and "
        "phase psi (radians) that drive it (in TOML an array of tables spine.extra_cable; "
        "docs/model.md, General spine)")

    @field_validator("extra_cable", mode="before")
    @classmethod
    def _records(cls, value: Any) -> Any:
        """Each record checked on its own, so that its message names its field."""
        if isinstance(value, str):
            value = extra_cables_from_text(value)
        if isinstance(value, Mapping):
            value = [value]
        if isinstance(value, (list, tuple)):
            return tuple(ExtraCable(**v) if isinstance(v, Mapping) else v for v in value)
        return value

    @field_serializer("extra_cable")
    def _dump_records(self, value: tuple[ExtraCable, ...]) -> list[dict[str, Any]]:
        """As plain records (``from``, not ``from_``), what TOML and JSON hold: the keys set
        to other than their defaults."""
        return [c.model_dump(by_alias=True, exclude_defaults=True) for c in value]

    def law(self, j: int) -> Law:
        """Cable j's force law (cable order: top, front side, bottom, rear side), each per-cable
        value or the shared one."""
        name = CABLE_KEYS[j]

        def pick(key: str, shared: Any) -> Any:
            value = getattr(self, f"{key}_{name}")
            return shared if value is None else value

        return Law(pick("k", self.k), pick("c", self.c), pick("cable", self.cable))

    @property
    def laws(self) -> tuple[Law, Law, Law, Law]:
        """The four cables' laws, in cable order (:meth:`law`)."""
        return tuple(self.law(j) for j in range(4))

    def extra_law(self, i: int) -> Law:
        """Extra cable i's force law, each of its own values or the shared one."""
        e = self.extra_cable[i]
        return Law(self.k if e.k is None else e.k, self.c if e.c is None else e.c,
                   self.cable if e.law is None else e.law)

    @property
    def extra_laws(self) -> tuple[Law, ...]:
        """The extra cables' laws, in their order (:meth:`extra_law`)."""
        return tuple(self.extra_law(i) for i in range(len(self.extra_cable)))


AMPLITUDES = tuple(f"A_{c}" for c in CABLE_KEYS)
PHASES = tuple(f"psi_{c}" for c in CABLE_KEYS)
TORQUES = tuple(f"T_{h}" for h in HALF_KEYS)
TORQUE_PHASES = tuple(f"psi_T_{h}" for h in HALF_KEYS)


class Actuation(_Checked):
    """The spine's actuators (docs/model.md, "Actuated spine"): a controller sets each cable's
    stroke u_j, its natural length becoming l_n,j + u_j, and the torque tau_i of each hinge
    between a rod and its wheel ("Hinge torques")."""

    model_config = _STRICT

    controller: Literal["none", "sine", "phase"] = Field(
        "none", description="none (passive), sine (u_j = A_j sin(2 pi f t + psi_j)) or phase "
        "(u_j = A_j sin(2 pi s + psi_j), s the front wheel's gait phase)")
    A_top: float = Field(0.0, description="stroke amplitude of the top cable T_f-T_r [m]; "
                     "|A| < its rest length")
    A_front: float = Field(0.0, description="stroke amplitude of the front side cable T_r-A_f [m]; "
                     "|A| < its rest length")
    A_bottom: float = Field(0.0, description="stroke amplitude of the bottom cable A_f-A_r [m]; "
                     "|A| < its rest length")
    A_rear: float = Field(0.0, description="stroke amplitude of the rear side cable A_r-T_f [m]; "
                     "|A| < its rest length")
    psi_top: float = Field(0.0, description="stroke phase of the top cable [rad]")
    psi_front: float = Field(0.0, description="stroke phase of the front side cable [rad]")
    psi_bottom: float = Field(0.0, description="stroke phase of the bottom cable [rad]")
    psi_rear: float = Field(0.0, description="stroke phase of the rear side cable [rad]")
    T_rear: float = Field(0.0, ge=-1e4, le=1e4, description="torque amplitude of the rear hinge, "
                          "on the rear rod from the rear wheel [N m] (docs/model.md, Hinge torques)")
    T_front: float = Field(0.0, ge=-1e4, le=1e4, description="torque amplitude of the front "
                           "hinge, on the front rod from the front wheel [N m]")
    psi_T_rear: float = Field(0.0, description="torque phase of the rear hinge [rad]")
    psi_T_front: float = Field(0.0, description="torque phase of the front hinge [rad]")
    f: float = Field(2.0, le=1e3, description="stroke frequency of the sine controller [Hz]; "
                     "must be > 0 with controller = sine")
    t_ramp: float = Field(2.0, ge=0, le=1e5, description="ramp-in time: strokes grow as "
                          "(1 - cos(pi t / t_ramp)) / 2 up to t_ramp [s]; 0 = no ramp")

    @model_validator(mode="after")
    def _controller(self) -> Actuation:
        if self.controller == "none" and (any(self.amplitudes) or any(self.torques)):
            named = ", ".join(f"{n} = {a:g}" for n, a in zip(AMPLITUDES + TORQUES,
                                                             self.amplitudes + self.torques) if a)
            raise ValueError(f"nonzero actuator amplitudes ({named}) need a controller: set "
                             f"controller = sine or phase (docs/model.md, Actuated spine)")
        if self.controller == "sine" and not self.f > 0:
            raise ValueError(f"the sine controller needs a frequency f > 0 Hz; got f = {self.f:g}")
        return self

    @property
    def amplitudes(self) -> tuple[float, float, float, float]:
        """A_j [m] in cable order (top, front side, bottom, rear side)."""
        return tuple(getattr(self, n) for n in AMPLITUDES)

    @property
    def phases(self) -> tuple[float, float, float, float]:
        """psi_j [rad] in cable order."""
        return tuple(getattr(self, n) for n in PHASES)

    @property
    def torques(self) -> tuple[float, float]:
        """T_i [N m] of the hinges, (rear, front)."""
        return tuple(getattr(self, n) for n in TORQUES)

    @property
    def torque_phases(self) -> tuple[float, float]:
        """psi_T,i [rad] of the hinges, (rear, front)."""
        return tuple(getattr(self, n) for n in TORQUE_PHASES)

    @property
    def driven(self) -> bool:
        """Whether the actuators can do work: a controller with a nonzero amplitude."""
        return bool(self.driven_actuators)

    @property
    def driven_hinges(self) -> tuple[int, ...]:
        """The hinges (0 rear, 1 front) whose torques can do work: nonzero amplitude, with a
        controller."""
        return self._nonzero(self.torques)

    @property
    def driven_actuators(self) -> tuple[int, ...]:
        """The actuators that can do work, in actuator order: cables 0..3, then the hinges 4
        (rear) and 5 (front) (the kernel's ``layout.HINGE``)."""
        return self.driven_cables + tuple(4 + h for h in self.driven_hinges)

    @property
    def driven_cables(self) -> tuple[int, ...]:
        """The cables (0..3, cable order) whose actuators can do work: nonzero amplitude, with a
        controller."""
        return self._nonzero(self.amplitudes)

    def _nonzero(self, amplitudes: tuple[float, ...]) -> tuple[int, ...]:
        if self.controller == "none":
            return ()
        return tuple(i for i, a in enumerate(amplitudes) if a != 0)


#: The longest run [s] without a cap in front steps ...
T_END_MAX = 1e5
#: ... and with one (max_steps_front > 0), as Monte Carlo's runs have: their t_end must never be
#: what stops them (analysis.mfpt.run_params).
T_END_MAX_CAPPED = 1e7


class Run(_Checked):
    """How to run: end time, integrator tolerances, outputs and the optional stop rules."""

    model_config = _STRICT

    t_end: float = Field(40.0, gt=0, le=T_END_MAX_CAPPED, description="simulated time [s] "
                         "(paper: 40 s); above 1e5 s only with max_steps_front > 0")
    rtol: float = Field(1e-10, gt=0, lt=1e-2, description="relative tolerance of DOP853; the "
                        "default closes the 40 s energy balance to ~1e-9 of E(0)")
    atol: float = Field(1e-10, gt=0, lt=1e-2, description="absolute tolerance [rad, rad/s, J]")
    max_step: float = Field(0.05, gt=0, description="largest integration step [s]; bounds how "
                            "long a guard can cross twice unseen")
    output_rate: float = Field(200.0, ge=0, le=1e5, description="time-series samples per second "
                               "[Hz]; 0 keeps events only")
    event_tol: float = Field(1e-12, gt=0, le=1e-9, description="touchdown and failure times are "
                             "located to this width [s]")
    simultaneous: float = Field(1e-10, ge=0, le=1e-6, description="guards crossing within this "
                                "many seconds of each other fire together [s]")
    stall_time: float = Field(5.0, gt=0, description="a wheel with no forward step for this long "
                              "has stalled [s]")
    stall_speed: float = Field(0.0, ge=0, description="a wheel whose step under way is slower "
                               "on average than this has stalled: no forward step for "
                               "2 R sin(pi/N) / stall_speed; 0: off [m/s]")
    rate_max: float = Field(1e3, gt=0, description="an angular rate above this is runaway "
                            "(diverged) [rad/s]")
    stop_on_lift_off: bool = Field(False, description="end the run when a stance foot's normal "
                                   "force turns negative (default: report it and go on)")
    max_steps_front: int = Field(0, ge=0, le=10 ** 9, description="end the run after this many "
                                 "forward steps of the front wheel, right after the last one's "
                                 "impact (t_end still applies); 0: no limit")
    gait_tol: float = Field(1e-6, gt=0, description="Poincare states repeating within this "
                            "(rad, rad/s, m) define the gait period")
    max_period: int = Field(8, ge=1, le=10, description="largest gait period looked for")

    @model_validator(mode="after")
    def _long_runs_count_steps(self) -> Run:
        if self.t_end > T_END_MAX and self.max_steps_front == 0:
            raise ValueError(f"t_end = {self.t_end:g} s is above {T_END_MAX:g} s, which only a "
                             f"run capped in front steps may go past (max_steps_front > 0: its "
                             f"terrain is drawn for its steps, not for its time)")
        return self


class Terrain(_Checked):
    """The ground under the walker (docs/model.md, "Uneven ground"): the plain slope (the
    default), random terrain added to it, a terrain profile from a CSV file, or the step terrain
    (a new offset at every forward touchdown)."""

    model_config = _STRICT

    terrain: Literal["random", "steps"] = Field(
        "random", description="random (knots every terrain_dx, heights sigma z_k; sigma = 0 is the "
        "plain slope) or steps (each forward touchdown meets the slope line shifted by "
        "sigma zeta; the mesh method's Markov model)")
    terrain_sigma: float = Field(0.0, ge=0, le=10.0, description="standard deviation of the "
                                 "terrain heights above the slope line [m]; 0: the plain slope")
    terrain_dx: float = Field(0.1, gt=0, le=1e3, description="spacing of the random terrain's "
                              "knots along x [m]")
    terrain_seed: int = Field(0, ge=0, le=2 ** 63 - 1, description="seed of the terrain's "
                              "draws (numpy.random.default_rng)")
    terrain_start: float = Field(0.5, ge=0, le=1e3, description="plain slope ahead of the front "
                                 "foot's start before the random terrain begins [m]")
    terrain_file: str | None = Field(None, min_length=1, max_length=4096, description="CSV file "
                                     "with the header x,h [m] (x strictly increasing, h added to "
                                     "the slope line); replaces the random terrain")

    @model_validator(mode="after")
    def _one_terrain(self) -> Terrain:
        if self.terrain == "steps" and self.terrain_file is not None:
            raise ValueError("terrain_file gives a terrain profile, which replaces the random "
                             "terrain; it has no meaning with terrain = steps")
        return self

    @property
    def rough(self) -> bool:
        """Whether the ground differs from the plain slope (a profile or steps with sigma > 0;
        a file is read when the run is packed: a file of zeros is the plain slope too)."""
        return self.terrain_file is not None or self.terrain_sigma > 0


SECTIONS: dict[str, type[BaseModel]] = {"walker": Walker, "spine": Spine,
                                         "actuation": Actuation, "run": Run,
                                         "terrain": Terrain}
FIELDS: dict[str, str] = {name: section for section, model in SECTIONS.items()
                          for name in model.model_fields}


class Config(_Checked):
    """A complete, checked set of parameters: the walker, its spine, the actuators and the run."""

    model_config = ConfigDict(frozen=True)

    walker: Walker = Walker()
    spine: Spine = Spine()
    actuation: Actuation = Actuation()
    run: Run = Run()
    terrain: Terrain = Terrain()

    @property
    def driven_extra_cables(self) -> tuple[int, ...]:
        """The extra cables (their indices) whose actuators can do work: nonzero amplitude ``A``
        (a checked config has a controller then)."""
        if self.actuation.controller == "none":
            return ()
        return tuple(i for i, c in enumerate(self.spine.extra_cable) if c.A != 0)

    @property
    def driven(self) -> bool:
        """Whether any actuator can do work: the four cables' and the hinges'
        (``Actuation.driven``) or an extra cable's."""
        return self.actuation.driven or bool(self.driven_extra_cables)

    @property
    def d(self) -> float:
        """Hub to rod crossing in the rest shape, kappa L [m] (Eq. 23)."""
        return self.spine.kappa * self.walker.L

    def rest_shape_lengths(self) -> list[float]:
        """Cable lengths in the rest shape (docs/model.md, Spine geometry) [m], in cable order:
        top, front side, bottom, rear side. These are the natural lengths unless the spine is
        read as balanced or prestressed (``spinewalk.geometry.natural_lengths``)."""
        L = self.walker.L
        a = self.spine.a
        d = self.d
        alpha = math.radians(self.spine.alpha)
        top = 2 * (L - d) * math.sin(alpha / 2)
        side = math.sqrt((L - d) ** 2 + (d - a) ** 2 + 2 * (L - d) * (d - a) * math.cos(alpha))
        bottom = 2 * (d - a) * math.sin(alpha / 2)
        return [top, side, bottom, side]

    def flat(self) -> dict[str, Any]:
        """Every parameter by its docs/model.md name (unset l_c, I_l resolved)."""
        out = {**self.walker.model_dump(), **self.spine.model_dump(),
               **self.actuation.model_dump(), **self.run.model_dump(),
               **self.terrain.model_dump()}
        out["l_c"] = self.walker.lc
        out["I_l"] = self.walker.Il
        out["extra_cable"] = [c.model_dump(by_alias=True, exclude_defaults=True)
                              for c in self.spine.extra_cable]
        return out

    def value(self, name: str) -> Any:
        """Parameter ``name``'s value in effect: as :meth:`flat`, with a per-wheel body
        (``m_front``) or per-cable law (``k_top``) that is unset resolved to its default.
        (:meth:`flat` keeps those unset, so that a base made of it still follows the shared
        values.)"""
        for half, side in enumerate(HALF_KEYS):
            for key, value in zip(BODY_KEYS, self.walker.body(half)):
                if name == f"{key}_{side}":
                    return value
        for j, cable in enumerate(CABLE_KEYS):
            for key, value in zip(("k", "c", "cable"), self.spine.law(j)):
                if name == f"{key}_{cable}":
                    return value
        flat = self.flat()
        if name not in flat:
            raise ParameterError(unknown_name(name, list(flat)))
        return flat[name]

    def replace(self, **overrides: Any) -> Config:
        """A new checked Config with some parameters changed by name."""
        return make_config(self, **overrides)

    def on_plain_slope(self) -> Config:
        """This walker on the plain slope (no terrain): the ground of its limit cycle."""
        if not self.terrain.rough:
            return self
        return self.replace(terrain="random", terrain_sigma=0.0, terrain_file=None)


def unknown_name(name: str, known: Sequence[str], where: str = "", what: str = "parameter") -> str:
    """"unknown parameter 'kapa' for Spine; did you mean 'kappa'?" (or the list of known names)."""
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(known)}"
    return f"unknown {what} '{name}'{' for ' + where if where else ''}; {hint}"


def _explain(err: ValidationError, model: type[BaseModel] | None = None) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "value"
        name = loc.split(".")[-1]
        field = name if name in FIELDS else loc
        got = e.get("input")
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            known = list(model.model_fields) if model is not None else list(FIELDS)
            lines.append(unknown_name(name, known, model.__name__ if model is not None else ""))
        elif field in FIELDS:
            allowed = _allowed(field)
            lines.append(f"invalid '{field}' = {_shown(got)}: {msg}"
                         + (f"; allowed: {allowed}" if allowed else "")
                         + f" ({_describe(field)})")
        elif e["loc"] and model is not None and name in model.model_fields:
            lines.append(f"invalid '{loc}': {msg}")
        else:
            lines.append(msg)
    return "; ".join(lines)


def _shown(value: Any, limit: int = 80) -> str:
    """A value as a message quotes it: its repr, cut to ``limit`` characters (a 100 kB string
    typed by mistake must not make a 100 kB message)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _allowed(name: str) -> str:
    """The range of a numeric field in interval notation, from its pydantic constraints."""
    info = SECTIONS[FIELDS[name]].model_fields[name]
    lo, hi, lo_b, hi_b = "-inf", "inf", "(", ")"
    for c in info.metadata:
        for attr, is_lo, bracket in (("gt", True, "("), ("ge", True, "["), ("lt", False, ")"),
                                     ("le", False, "]")):
            if hasattr(c, attr):
                value = f"{getattr(c, attr):.6g}"
                if is_lo:
                    lo, lo_b = value, bracket
                else:
                    hi, hi_b = value, bracket
    if lo == "-inf" and hi == "inf":
        return ""
    return f"{lo_b}{lo}, {hi}{hi_b}"


def _describe(name: str) -> str:
    info = SECTIONS[FIELDS[name]].model_fields[name]
    return info.description or ""


def _points(L: float, a: float) -> dict[str, float]:
    return {"H": 0.0, "A": a, "T": L}


def parse_point(text: str, L: float, a: float, where: str = "point") -> tuple[int, float]:
    """``WHEEL:POINT`` as (half, s): WHEEL rear (0) or front (1), POINT H (s = 0, the hub), A
    (s = a), T (s = L) or a distance s [m] along that rod from its hub, 0 <= s <= L."""
    wheel, sep, point = str(text).partition(":")
    wheel, point = wheel.strip(), point.strip()
    if not sep or wheel not in HALF_KEYS:
        raise ParameterError(f"invalid {where} '{text}': expected WHEEL:POINT with WHEEL rear or "
                             f"front (e.g. rear:H, front:A, rear:T, front:0.75)")
    names = _points(L, a)
    if point in names:
        return HALF_KEYS.index(wheel), names[point]
    try:
        s = float(point)
    except ValueError:
        raise ParameterError(f"invalid {where} '{text}': unknown point name '{point}' (known: "
                             f"H, A, T, or a distance s in metres along the rod)") from None
    if not 0 <= s <= L:
        raise ParameterError(f"invalid {where} '{text}': s = {point} m is off the rod; allowed: "
                             f"0 <= s <= L = {L:g} m")
    return HALF_KEYS.index(wheel), s


def check_extra_cables(config: Config) -> None:
    """Each extra cable's ends are points of the rods (:func:`parse_point`), two different ones
    (with a = 0, H and A of one wheel are the same point), not at the same place at the start;
    a driven one (A != 0) needs a controller and |A| < its natural length (:func:`check_strokes`'s
    rule)."""
    from .geometry import extra_cable_lengths  # (geometry imports this module)

    L, a = config.walker.L, config.spine.a
    for i, cable in enumerate(config.spine.extra_cable):
        where = f"extra_cable[{i}]"
        if cable.A != 0 and config.actuation.controller == "none":
            raise ParameterError(f"invalid '{where}.A' = {cable.A:g}: a driven extra cable needs "
                                 f"a controller: set controller = sine or phase (docs/model.md, "
                                 f"Actuated spine)")
        p = parse_point(cable.from_, L, a, f"'{where}.from'")
        q = parse_point(cable.to, L, a, f"'{where}.to'")
        if p == q:
            raise ParameterError(f"invalid '{where}': a cable from a point to itself "
                                 f"({cable.from_} and {cable.to} are the same point)")
    for i, length in enumerate(extra_cable_lengths(config)):
        c = config.spine.extra_cable[i]
        if not length > 1e-12 * L:
            raise ParameterError(f"invalid 'extra_cable[{i}]': a zero-length cable ({c.from_} "
                                 f"and {c.to} meet at the start state)")
        ln = length if c.natural_length is None else c.natural_length
        if abs(c.A) >= ln:
            raise ParameterError(f"invalid 'extra_cable[{i}].A' = {c.A:g}: a stroke this large "
                                 f"could make the cable's natural length l_n + u negative; "
                                 f"allowed: |A| < l_n = {ln:.6g} m (this extra cable's natural "
                                 f"length)")


def make_config(base: Config | None = None, **params: Any) -> Config:
    """Build a checked :class:`Config` from docs/model.md names (``alpha=140, k=200, t_end=10``).

    Raises :class:`ParameterError` for unknown names, values out of range, NaN/inf, or a spine
    shape that breaks ``0 <= a < d = kappa L < L``.
    """
    base = base or Config()
    unknown = [k for k in params if k not in FIELDS]
    if unknown:
        raise ParameterError(unknown_name(unknown[0], list(FIELDS)))
    parts = {}
    for section, model in SECTIONS.items():
        current = getattr(base, section).model_dump(exclude_unset=True)
        current.update({k: v for k, v in params.items() if FIELDS[k] == section})
        parts[section] = model(**current)  # a ParameterError if a value is out of range
    config = Config(**parts)
    check_shape(config)
    if config.spine.extra_cable:
        check_extra_cables(config)
    if config.terrain.terrain_file is not None:
        from .terrain import check_terrain  # (terrain imports this module)

        check_terrain(config)
    if config.spine.natural_length == "rest_shape" and config.spine.prestress == 0:
        check_strokes(config, config.rest_shape_lengths())  # else: once the lengths are known
    return config


def as_config(config: Config | Mapping[str, Any] | None, params: Mapping[str, Any]) -> Config:
    """A checked Config from a Config, a dict of docs/model.md-named parameters or None (defaults),
    with ``params`` applied on top."""
    if config is None:
        return make_config(**params)
    if isinstance(config, Config):
        return make_config(config, **params)
    if isinstance(config, Mapping):
        return make_config(**{**config, **params})
    raise ParameterError("config must be a spinewalk Config, a dict of parameters or None")


def check_shape(config: Config) -> None:
    """The rest shape of the X must exist: 0 <= a < d < L (docs/model.md, Spine)."""
    d = config.d
    a = config.spine.a
    if not a < d:
        raise ParameterError(f"invalid 'a' = {a}: the lower cable point must lie below the rods' "
                             f"crossing, 0 <= a < d = kappa L = {d:g} m")


def check_strokes(config: Config, natural_lengths: Sequence[float]) -> None:
    """No stroke may make a natural length reach 0: |A_j| < l_n,j (docs/model.md, Actuated spine;
    the ramp keeps |u_j| <= |A_j|)."""
    for name, amp, ln in zip(AMPLITUDES, config.actuation.amplitudes, natural_lengths):
        if abs(amp) >= ln:
            raise ParameterError(f"invalid '{name}' = {amp:g}: a stroke this large could make the "
                                 f"cable's natural length l_n + u negative; allowed: |{name}| < "
                                 f"l_n = {ln:.6g} m (this spine's natural length of that cable)")


def read_toml(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """A TOML file's tables, or a ParameterError saying why it cannot be read."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"{what} not found: {path}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ParameterError(f"{what} {path} is not valid TOML: {err}") from None
    except RecursionError:  # tomllib recurses once per level of nested arrays and tables
        raise ParameterError(f"{what} {path}: values nested too deeply to read") from None


def load_toml(path: str | Path) -> dict[str, Any]:
    """Parameters from a TOML file, flat (``alpha = 140``) or in [walker]/[spine]/[actuation]/[run]
    tables."""
    return flatten_params(read_toml(path), path)


def flatten_params(data: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """Parameters by docs/model.md name from TOML tables, flat or in [walker]/[spine]/[actuation]/
    [run] sections;
    unknown names are a ParameterError citing ``path``."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        if key in SECTIONS and isinstance(value, dict):
            for name, v in value.items():
                if FIELDS.get(name) != key:
                    raise ParameterError(f"{path}: unknown parameter '{name}' in [{key}] "
                                         f"(known there: {', '.join(SECTIONS[key].model_fields)})")
                flat[name] = v
        elif key in FIELDS:
            flat[key] = value
        else:
            raise ParameterError(f"{path}: unknown parameter '{key}' (known: {', '.join(FIELDS)})")
    return flat


def parse_assignment(text: str) -> tuple[str, Any]:
    """``NAME=VALUE`` from the command line, VALUE read as int, float, bool or bare word."""
    name, sep, raw = text.partition("=")
    name = name.strip()
    raw = raw.strip()
    if not sep or not name or not raw:
        raise ParameterError(f"malformed --set '{text}': expected NAME=VALUE, e.g. --set k=200")
    if name not in FIELDS:
        raise ParameterError(unknown_name(name, list(FIELDS)) + " (in --set)")
    return name, parse_value(raw)


_EXPONENT = re.compile(r"[eE]([+-]?\d+)$")
MAX_EXPONENT = 400  # beyond a float's range (1e308, 5e-324): Fraction('1e999999999') is exact,
#                     and computing 10**999999999 takes hours


def check_exponent(text: str, where: str) -> None:
    """Refuse a decimal exponent beyond any float's (ParameterError), before exact arithmetic."""
    m = _EXPONENT.search(text.strip())
    if m and (len(m.group(1)) > 6 or abs(int(m.group(1))) > MAX_EXPONENT):
        raise ParameterError(f"{where}: '{text.strip()}' is out of range (an exponent beyond "
                             f"+-{MAX_EXPONENT})")


def parse_value(raw: str) -> Any:
    low = raw.lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(raw)
        except ValueError:
            pass
    return raw

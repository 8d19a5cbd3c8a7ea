"""How a run ended (:class:`Outcome`) and why (:class:`Cause`), as enums (docs/model.md,
"Outcomes a run must tell apart").

A Cause's value is the kernel's integer code (``spinewalk._kernel.layout``: the negative
``EndCause`` codes, or the index ``G_*`` of the guard that ended the run), so a stored code reads
back with ``Cause(code)``; its text is ``.message`` (and ``str()``), for people only.
"""

from __future__ import annotations

import enum

from .. import _kernel as K


class Outcome(enum.StrEnum):
    """How a run ended (docs/model.md, "Outcomes a run must tell apart")."""

    WALKING = "walking"  # reached t_end still stepping forward
    FELL = "fell"  # a rod's top reached the ground
    COLLAPSED = "collapsed"  # the rods no longer cross between their cable points
    STALLED = "stalled"  # a backward touchdown, no forward step for stall_time, or too slow
    LIFTED_OFF = "lifted_off"  # a normal force turned negative (only with stop_on_lift_off)
    DIVERGED = "diverged"  # non-finite or runaway state, or the integrator failed

    def __str__(self) -> str:
        return self.value

    @classmethod
    def from_code(cls, code: int) -> Outcome:
        """The Outcome of a kernel outcome code (``_kernel.layout.WALKING`` ...)."""
        return _OUTCOME_OF_CODE[int(code)]

    @property
    def code(self) -> int:
        """The kernel's integer code of this outcome (what a store keeps)."""
        return _CODE_OF_OUTCOME[self]


_OUTCOME_OF_CODE = {K.WALKING: Outcome.WALKING, K.FELL: Outcome.FELL,
                    K.COLLAPSED: Outcome.COLLAPSED, K.STALLED: Outcome.STALLED,
                    K.LIFTED_OFF: Outcome.LIFTED_OFF, K.DIVERGED: Outcome.DIVERGED}
_CODE_OF_OUTCOME = {outcome: code for code, outcome in _OUTCOME_OF_CODE.items()}


class Cause(enum.IntEnum):
    """Why a run ended: the kernel's code as the value, the text as ``.message``."""

    message: str

    def __new__(cls, code: int, message: str) -> Cause:
        member = int.__new__(cls, code)
        member._value_ = code
        member.message = message
        return member

    def __str__(self) -> str:
        return self.message

    INTERRUPTED = int(K.EndCause.INTERRUPTED), "interrupted (SIGINT, Ctrl-C)"
    FRONT_STEPS = (int(K.EndCause.FRONT_STEPS),
                   "stopped after the requested number of front steps")
    EVENTS_FULL = (int(K.EndCause.EVENTS_FULL),
                   "event buffer full (more than 200 touchdowns per second)")
    SOLVER_FAILURE = (int(K.EndCause.SOLVER),
                      "integrator failure (step size underflow or non-finite state)")
    T_END = int(K.EndCause.T_END), "reached t_end"
    BACK_REAR = K.G_BACK_R, "rear wheel rolled back (backward touchdown)"
    BACK_FRONT = K.G_BACK_F, "front wheel rolled back (backward touchdown)"
    FALL_REAR = K.G_FALL_R, "top of the rear rod reached the ground"
    FALL_FRONT = K.G_FALL_F, "top of the front rod reached the ground"
    COLLAPSE_REAR_LOW = K.G_COLLAPSE + 0, "rods cross below the rear rod's lower cable point"
    COLLAPSE_REAR_HIGH = K.G_COLLAPSE + 1, "rods cross above the rear rod's top"
    COLLAPSE_FRONT_LOW = K.G_COLLAPSE + 2, "rods cross below the front rod's lower cable point"
    COLLAPSE_FRONT_HIGH = K.G_COLLAPSE + 3, "rods cross above the front rod's top"
    LIFT_OFF_REAR = K.G_LIFT_R, "rear foot's normal force turned negative"
    LIFT_OFF_FRONT = K.G_LIFT_F, "front foot's normal force turned negative"
    RUNAWAY = K.G_RUNAWAY, "an angular rate exceeded rate_max"
    STALL_REAR = K.G_STALL_R, "rear wheel made no forward step for stall_time"
    STALL_FRONT = K.G_STALL_F, "front wheel made no forward step for stall_time"
    SLOW_REAR = K.G_SLOW_R, "rear wheel's step slower on average than stall_speed"
    SLOW_FRONT = K.G_SLOW_F, "front wheel's step slower on average than stall_speed"


#: The texts by code, in the order of the kernel codes before this module existed (-1, -2, -3,
#: -4, then the guards); the sweep's stored cause table was built from it. INTERRUPTED is not
#: here: an interrupted run raises KeyboardInterrupt and is never stored.
LEGACY_CAUSE_MESSAGES: dict[int, str] = {
    int(c): c.message for c in (Cause.T_END, Cause.SOLVER_FAILURE, Cause.EVENTS_FULL,
                                Cause.FRONT_STEPS, *(c for c in Cause if c >= 0))}

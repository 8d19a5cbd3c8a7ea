"""Layout of the arrays the compiled kernels share (docs/model.md): the packed model vector and
run-state array (``Packed``), the slots of the state ``y``, the guard table (``GUARD_TABLE``: the
guards' indices, directions and names), outcome and cause codes (``EndCause``) and event-record
columns. Everything here is plain Python and numpy (no numba), so that it loads with the package;
the compiled kernels see these module-level numbers, tuples and arrays as compile-time constants.

State ``y`` (reduced coordinates: each half's stance foot is fixed and lives in ``p.data``)::

    [theta_r, gamma_r, theta_f, gamma_f, dtheta_r, dgamma_r, dtheta_f, dgamma_f, E_damp]

The kernels name its slots (``TH_R`` ... ``DGA_F``, and per half ``THETA[half]`` ...) and never
compute an index into it from a wheel's number.

``E_damp`` is the energy dissipated by the cables so far (a quadrature carried along so that the
energy balance is a check of the integrator). A run whose actuators can do work (a controller
with a nonzero amplitude) carries one more quadrature per driven actuator (nonzero amplitude), in
actuator order (the four cables in cable order, then the rear and front hinges): its net work
W_j = int P_j dt, a smooth integrand (``P_WORK_INDEX`` says where; at most ``NY_MAX``
components). The positive
work sum_j int max(P_j, 0) dt is accumulated from them by the run loop between the located sign
changes of each P_j (guards ``G_CLIP`` and ``G_STROKE_TURN`` of the cables, ``G_HINGE_TORQUE`` and
``G_HINGE_TURN`` of the hinges; run-state ``D_WORK_*``), so no kink enters the integration. A
run that cannot do work leaves them out: they would be identically zero, and the integrator's
error norm is a mean over the state, so carrying them would change the passive walker's steps.

Driven extra cables (any number: no guards of their own) share two more quadratures after the
W_j (``P_EXTRA_WORK``): their net work W_x = sum_j int P_j dt and their positive work
W_x+ = sum_j int max(P_j, 0) dt, whose kinks (no located sign changes) the step-size control
resolves, as it does an extra cable's slack switches.
"""

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .directions import EITHER, FALLING, RISING

# ---- the packed arrays: model (what the walker is) and data (what the run is doing) -------------
# Every model function takes ``p = Packed(model, data)`` (MuJoCo's mjModel / mjData split):
# ``p.model`` is built once from the validated parameters and is read-only (a kernel that writes
# to it does not compile); ``p.data`` is the run state that the hybrid run loop owns and changes
# at resets. The generic integrator passes ``p`` through without looking inside.


class Packed(NamedTuple):
    """The kernels' packed arrays: the read-only model vector and the run-state array."""

    model: np.ndarray  # P_SIZE floats, read-only
    data: np.ndarray  # D_SIZE floats, changed by the run loop


def frozen(values) -> np.ndarray:
    """A read-only float copy of ``values`` (the model vector's type in the kernels)."""
    out = np.array(values, dtype=np.float64)
    out.flags.writeable = False
    return out


# Model vector
P_M, P_I, P_R, P_L, P_ML, P_LC, P_IL, P_G, P_PHI, P_K, P_C, P_A, P_ALPHA0, P_CABLE = range(14)
P_LN = 14  # 4 natural lengths, in cable order
P_STALL_TIME = 18  # seconds without a forward step that count as stalled
P_RATE_MAX = 19  # rad/s above which the state counts as runaway
# The cable actuators (docs/model.md, "Actuated spine"): controller code, sine frequency [Hz],
# ramp-in time [s], and per cable (cable order) the amplitude [m] and phase [rad].
P_CONTROL = 20
P_FREQ = 21
P_T_RAMP = 22
P_AMP = 23  # 4 amplitudes
P_PSI = 27  # 4 phases
P_SIN_PSI = 31  # 4 values sin(psi_j), so that a stroke costs one sine and cosine for all cables
P_COS_PSI = 35  # 4 values cos(psi_j)
# 6 values, in actuator order (4 cables, then the rear and front hinges): index in y of actuator
# j's W_j, or -1 (not driven: no work carried)
P_WORK_INDEX = 39
# The hinge-torque actuators between each rod and its wheel (docs/model.md, "Hinge torques"): per
# half (rear, front) the torque amplitude [N m], its phase [rad], and sin/cos of the phase.
P_TORQUE = 45  # 2 amplitudes
P_PSI_T = 47  # 2 phases
P_SIN_PSI_T = 49  # 2 values sin(psi_T)
P_COS_PSI_T = 51  # 2 values cos(psi_T)
# Seconds without a forward step after which that step's mean speed is below stall_speed: the
# step's chord 2 R sin(pi/N) / stall_speed, or inf when stall_speed = 0 (off: the guard never falls).
P_SLOW_TIME = 53
# The ground (docs/model.md, "Uneven ground"): which one, tan(phi), the size of its arrays, and the
# x [m] that no hub may pass (the random terrain's knots run out beyond it; inf: no such end).
# The ground's arrays follow the fixed part of the vector (P_GROUND): a profile's knots x[n] then
# h[n] (TERRAIN_PROFILE), or the step terrain's offsets [m] of the rear wheel's forward touchdowns
# [n] then the front's [n] (TERRAIN_STEPS). The plain slope has none.
P_TERRAIN = 54
P_TAN_PHI = 55
P_N_GROUND = 56
P_GROUND_END = 57
# The general spine (docs/model.md, "General spine"). Each half's bodies, by half (REAR, FRONT):
# hub mass [kg], hub inertia [kg m^2], rod mass [kg], hub to rod centre of mass [m], rod inertia
# about its centre of mass [kg m^2]. The shared slots P_M ... P_IL above hold the walker's shared
# values as set; the dynamics read these.
P_MASS = (58, 59)
P_HUB_I = (60, 61)
P_ROD_M = (62, 63)
P_ROD_LC = (64, 65)
P_ROD_I = (66, 67)
# Each of the four cables' force law, in cable order: stiffness [N/m], damping [N s/m] and law
# (CABLE_LINEAR / CABLE_TENSION_ONLY). P_CABLE is CABLE_TENSION_ONLY when any cable (of the four or
# the extra ones) is tension-only: it switches the tension-only machinery on.
P_CABLE_K = 68  # 4 values
P_CABLE_C = 72  # 4 values
P_CABLE_LAW = 76  # 4 values
# Extra cables between named points of the rods: how many, and where their records start (they
# follow the ground's arrays), each record EXTRA_SIZE floats at EX_* offsets.
P_N_EXTRA = 80
P_EXTRA = 81
# Index in y of the driven extra cables' net work W_x = sum_j int P_j dt, their positive work
# W_x+ = sum_j int max(P_j, 0) dt following it; -1 when no extra cable is driven (every extra
# cable's amplitude 0, or no controller).
P_EXTRA_WORK = 82
P_SIZE = 83  # the fixed part
P_GROUND = P_SIZE
TERRAIN_SLOPE = 0.0
TERRAIN_PROFILE = 1.0
TERRAIN_STEPS = 2.0
N_CABLES = 4
# An extra cable's record: its ends (the half and the distance s [m] along that rod from its hub),
# force law (stiffness, damping, law code), natural length [m], and its actuator as the four
# cables' (docs/model.md, "Actuated spine"): stroke amplitude [m], phase [rad], sin and cos of the
# phase.
EX_HALF_P, EX_S_P, EX_HALF_Q, EX_S_Q, EX_K, EX_C, EX_LAW, EX_LN = range(8)
EX_A, EX_PSI, EX_SIN_PSI, EX_COS_PSI = range(8, 12)
EXTRA_SIZE = 12
N_ACTUATORS = 6  # the 4 cable actuators, then the 2 hinge torques (rear, front)
HINGE = 4  # actuator index of the rear hinge (the front one is HINGE + 1)

# Run-state array
D_FEET = 0  # x_r, z_r, x_f, z_f of the stance feet [m]
N_FEET = 4
D_FOOT_X = (D_FEET, D_FEET + 2)  # by half (REAR, FRONT): a stance foot's x [m]
D_FOOT_Z = (D_FEET + 1, D_FEET + 3)  # by half: a stance foot's z [m]
D_LAST_STEP = 4  # time of each wheel's last forward step (rear, front) [s], for the stall guard
# Positive actuator work: W+ up to the last event, and each actuator's net work W_j then. Between
# two events no P_j changes sign (its sign changes are guards), so W+ at any time is
# D_WORK_POS + sum_j max(W_j - D_WORK_BASE_j, 0).
D_WORK_POS = 6  # [J]
D_WORK_BASE = 7  # 6 values [J], in actuator order
# Each tension-only cable's locked regime, in cable order (docs/model.md, The integrator): between
# two events the run integrates one smooth force law per cable, slack (F = 0), taut (F = k s +
# c ds/dt, whatever its sign) or clipped (taut but F = 0), and the cable's guards are signed so that
# they fall through 0 where the law stops holding; at that event the regime changes (witness.
# relock). FREE (0, what a new run-state array holds) evaluates max(F, 0) at every call instead:
# the gait analysis' flow, the observables, and a cable whose switches chatter.
D_REGIME = 13  # 4 values
# Set (1) by the dynamics when a locked cable's law no longer holds at the state it is evaluated
# at; the integrator reads and clears it around each step (walker.stage_alarm), and scans a step
# whose stages saw one for the first crossing inside it.
D_ALARM = 17
# The ground under each stance foot (by half, REAR then FRONT): a profile's local unit normal
# (nx, nz) of the segment under the foot (D_NORMAL_X/Z), and the step terrain's offsets [m] of the
# line through the foot (D_OFFSET), of the line its next forward touchdown meets (D_NEXT, drawn at
# its last forward touchdown), of its previous foot's line (D_PREV, for a backward touchdown), and
# how many offsets it has drawn (D_DRAWS).
D_NORMAL_X = (18, 19)
D_NORMAL_Z = (20, 21)
D_OFFSET = (22, 23)
D_NEXT = (24, 25)
D_PREV = (26, 27)
D_DRAWS = (28, 29)
# Step-to-step feedback (docs/model.md, "Feedback controllers"): the controller's memory. Each
# actuator's amplitude and phase are the phase controller's (P_AMP, P_PSI, P_TORQUE, P_PSI_T) plus
# a correction that blends from D_FB_FROM to D_FB_TO with b(sigma) = (1 - cos(pi sigma)) / 2,
# sigma clipped to [0, 1]: the gait phase s over a front step (FB_PHASE), or (t - D_FB_T0) /
# D_FB_DT over a control interval (FB_TIME). b and b' are 0 at sigma = 0 and b = 1, b' = 0 at
# sigma = 1, so each stroke and its rate are continuous where a new target is set. The 12
# corrections: the 6 actuators' amplitudes [m or N m] (cables in cable order, then the rear and
# front hinges), then their 6 phases [rad]. D_FB_CLOCK says what the strokes do with the memory,
# decided once by whoever writes it (walker.memory_mode), not at each right-hand side: FB_OFF (0,
# what a new run-state array holds) leaves the phase controller as it is (every correction 0);
# FB_HOLD adds constant amplitude corrections (no correction changes over the step, no phase is
# corrected: no blend); FB_PHASE and FB_TIME blend with their clock.
D_FB_CLOCK = 30
D_FB_T0 = 31  # [s]
D_FB_DT = 32  # [s]
N_FB = 12  # corrections: 6 amplitudes, then 6 phases
D_FB_FROM = 33  # 12 values
D_FB_TO = 45  # 12 values
D_SIZE = 57
FB_OFF = 0.0
FB_PHASE = 1.0
FB_TIME = 2.0
FB_HOLD = 3.0

CABLE_LINEAR = 0.0
CABLE_TENSION_ONLY = 1.0

# Regimes of a tension-only cable (D_REGIME).
REGIME_FREE = 0.0
REGIME_SLACK = 1.0
REGIME_TAUT = 2.0
REGIME_CLIPPED = 3.0

# Controller codes (P_CONTROL), in the order of Actuation.controller's choices.
CONTROL_NONE = 0.0
CONTROL_SINE = 1.0
CONTROL_PHASE = 2.0
CONTROLLERS = ("none", "sine", "phase")

# ---- the state y ----------------------------------------------------------------------------------
REAR = 0
FRONT = 1
N_HALVES = 2
HALVES = ("rear", "front")
N_Q = 4  # coordinates: each half's wheel angle theta and rod angle gamma
TH_R, GA_R, TH_F, GA_F = range(N_Q)
RATE = N_Q  # the rates follow the coordinates: y[RATE + i] is coordinate i's rate
DTH_R, DGA_R, DTH_F, DGA_F = range(RATE, RATE + N_Q)
N_MECH = 2 * N_Q  # the mechanical state y[:N_MECH], coordinates and rates
# The slots of each half's coordinates and rates, by half (REAR, FRONT): y[THETA[half]] ...
THETA = (TH_R, TH_F)
GAMMA = (GA_R, GA_F)
DTHETA = (DTH_R, DTH_F)
DGAMMA = (DGA_R, DGA_F)
Y_DAMP = N_MECH  # E_damp, the energy the cables dissipated [J]
NY = Y_DAMP + 1
Y_WORK = NY  # first W_j = int P_j dt, a driven actuator's net work [J] (driven runs only)
N_EXTRA_WORK = 2  # the driven extra cables' W_x and W_x+ (P_EXTRA_WORK), after the W_j
NY_MAX = NY + N_ACTUATORS + N_EXTRA_WORK  # a driven state has NY < len(y) <= NY_MAX components

# Cables, in the paper's order S_a -> S_b -> S_c -> S_d -> S_a with S_a = T_f (docs/model.md):
# 1: T_f - T_r (top), 2: T_r - A_f (front side), 3: A_f - A_r (bottom), 4: A_r - T_f (rear side).
CABLE_NAMES = ("top", "front_side", "bottom", "rear_side")

# ---- guards: the table ------------------------------------------------------------------------------
# Every guard (witness function) the integrator watches, in groups: a group's name, its members'
# names, the direction in which its crossings count (directions.py), the function of ``witness``
# that computes its members, and what the integrator's root search (``witness.guard``) computes to
# evaluate one of its members: the state alone (LOCATE_STATE), the controller's output
# (LOCATE_ACTUATORS), the cable forces too (LOCATE_MECHANICS: no ground reaction), or every guard
# at once, as ``witness.guards`` does (LOCATE_ALL). The cheaper evaluations serve the guards
# located most often, in driven and tension-only runs. The guard indices (G_*), directions
# (GUARD_DIRECTION) and names (GUARD_NAMES) below are generated from the table, in its order;
# a run's cause code is the index of the guard that ended it, so the order is part of the stored
# results and new groups go at the end.
LOCATE_STATE, LOCATE_ACTUATORS, LOCATE_MECHANICS, LOCATE_ALL = range(4)


class GuardGroup(NamedTuple):
    """One row of the guard table."""

    name: str
    members: tuple[str, ...]  # ("",) for a group of one
    direction: int  # directions.RISING, FALLING or EITHER (relock may lock a cable's: LOCKED)
    function: str  # the function of ``witness`` that returns the members' values, in order
    locate: int  # LOCATE_*: what guard(k) computes to evaluate one member


GUARD_TABLE = (
    # A forward touchdown, theta - (phi + alpha0), rising: the next leg reaches the ground.
    GuardGroup("touch", HALVES, RISING, "touchdown_guards", LOCATE_ALL),
    # A backward touchdown, theta - (phi - alpha0), falling: the wheel rolls back onto its last leg.
    GuardGroup("back", HALVES, FALLING, "backward_guards", LOCATE_ALL),
    # The rod top's height above the slope.
    GuardGroup("fall", HALVES, FALLING, "fall_guards", LOCATE_ALL),
    # Where the rods cross, against each rod's cable points (a, L): the X must cross between them.
    GuardGroup("collapse", ("rear_low", "rear_high", "front_low", "front_high"), FALLING,
               "collapse_guards", LOCATE_ALL),
    # The stance foot's normal force.
    GuardGroup("lift", HALVES, FALLING, "lift_guards", LOCATE_ALL),
    # rate_max less the fastest angular rate.
    GuardGroup("runaway", ("",), FALLING, "runaway_guard", LOCATE_ALL),
    # Time left before stall_time without a forward step.
    GuardGroup("stall", HALVES, FALLING, "stall_guards", LOCATE_ALL),
    # Switches of tension-only cables, watched for those cables only: the force jumps (by c dD/dt)
    # when a cable turns taut (slack: stretch D - l_n) and kinks where damping would make a taut
    # cable push (clip: k (D - l_n) + c dD/dt). The integrator steps to each switch. In a locked
    # regime (D_REGIME) both are signed to be > 0 while the regime's law holds and are watched
    # with direction LOCKED (falling, a start at exactly 0 included); free, they are raw and
    # watched either way.
    GuardGroup("slack", CABLE_NAMES, EITHER, "slack_guards", LOCATE_MECHANICS),
    GuardGroup("clip", CABLE_NAMES, EITHER, "clip_guards", LOCATE_MECHANICS),
    # Turning points of each actuator's stroke, du_j/dt = 0, watched either way in driven runs
    # (for the cables with a nonzero amplitude). The positive work sums max(P_j, 0) with
    # P_j = -F_j du_j/dt, whose sign changes where F_j = 0 (the clip guard
    # k (D - l) + c (dD/dt - du/dt), or a slack switch) or du_j/dt = 0 (this guard); the run loop
    # closes each sign-definite stretch of W_j at these events (D_WORK_*). Watching the two
    # factors apart locates a short lobe of P_j between a zero of each, which one guard on P_j
    # would miss when a step spans both.
    GuardGroup("stroke_turn", CABLE_NAMES, EITHER, "stroke_turn_guards", LOCATE_ACTUATORS),
    # The same for the hinge torques, watched either way for the driven hinges (nonzero
    # amplitude): the hinge power tau_i (dgamma_i/dt - dtheta_i/dt) changes sign where the torque
    # tau_i = 0 (hinge_torque) or the rod's rate relative to its wheel is 0 (hinge_turn).
    GuardGroup("hinge_torque", HALVES, EITHER, "hinge_torque_guards", LOCATE_ACTUATORS),
    GuardGroup("hinge_turn", HALVES, EITHER, "hinge_turn_guards", LOCATE_STATE),
    # Time left before the mean speed of the step under way is below stall_speed.
    GuardGroup("slow", HALVES, FALLING, "slow_guards", LOCATE_ALL),
    # The end of the ramp-in, t_ramp - t, watched in driven runs with t_ramp > 0: the ramp's
    # second derivative jumps there (from -pi^2 / (2 t_ramp^2) to 0), so the strokes'
    # accelerations do, and a step across it loses its order; the run steps to it and goes on.
    GuardGroup("ramp", ("",), FALLING, "ramp_guard", LOCATE_ALL),
    # The room left on the random terrain: P_GROUND_END less the farther hub's x. The run stops
    # there (the caller draws a longer terrain, the same up to there, and runs again).
    GuardGroup("terrain_end", ("",), FALLING, "terrain_end_guard", LOCATE_STATE),
)


def _guard_indices(name: str) -> tuple[int, ...]:
    """The indices of group ``name``'s members: the table's groups follow each other."""
    first = 0
    for row in GUARD_TABLE:
        if row.name == name:
            return tuple(range(first, first + len(row.members)))
        first += len(row.members)
    raise KeyError(name)


N_GUARDS = sum(len(row.members) for row in GUARD_TABLE)
GUARD_NAMES = tuple(f"{row.name}_{member}" if member else row.name
                    for row in GUARD_TABLE for member in row.members)
GUARD_DIRECTION = np.array([row.direction for row in GUARD_TABLE for _ in row.members],
                           dtype=np.int64)
GUARD_LOCATE = np.array([row.locate for row in GUARD_TABLE for _ in row.members], dtype=np.int64)
# Each guard's group, as the range [GUARD_GROUP_FIRST[k], GUARD_GROUP_END[k]) of its indices.
_SIZES = [len(row.members) for row in GUARD_TABLE]
GUARD_GROUP_FIRST = np.repeat(np.cumsum([0] + _SIZES[:-1]), _SIZES).astype(np.int64)
GUARD_GROUP_END = GUARD_GROUP_FIRST + np.repeat(_SIZES, _SIZES).astype(np.int64)
# Each group's first index (G_TOUCH ...; a member is first + its number: G_TOUCH + half,
# G_SLACK + cable), and the members by name where the kernels or the causes name them.
G_TOUCH_R, G_TOUCH_F = _guard_indices("touch")
G_BACK_R, G_BACK_F = _guard_indices("back")
G_FALL_R, G_FALL_F = _guard_indices("fall")
G_COLLAPSE = _guard_indices("collapse")[0]  # rear low, rear high, front low, front high
G_LIFT_R, G_LIFT_F = _guard_indices("lift")
(G_RUNAWAY,) = _guard_indices("runaway")
G_STALL_R, G_STALL_F = _guard_indices("stall")
G_SLACK = _guard_indices("slack")[0]  # one per cable, in cable order
G_CLIP = _guard_indices("clip")[0]
G_STROKE_TURN = _guard_indices("stroke_turn")[0]
G_HINGE_TORQUE = _guard_indices("hinge_torque")[0]  # by half
G_HINGE_TURN = _guard_indices("hinge_turn")[0]
G_SLOW_R, G_SLOW_F = _guard_indices("slow")
(G_RAMP,) = _guard_indices("ramp")
(G_TERRAIN_END,) = _guard_indices("terrain_end")
G_TOUCH, G_BACK, G_FALL, G_LIFT, G_STALL, G_SLOW = (
    G_TOUCH_R, G_BACK_R, G_FALL_R, G_LIFT_R, G_STALL_R, G_SLOW_R)
N_COLLAPSE = len(_guard_indices("collapse"))
# The guards after which the run goes on (cable switches, the actuators' sign changes, the ramp's
# end: from G_SLACK on, the terminal G_SLOW_* included) are watched for chattering: one firing
# again this soon after its last firing is sliding along its zero. Its guard is then switched off
# until the next touchdown (a cable's force law then follows its state: witness.free_cable), and
# the step-size control takes over.
CHATTER_S = 1e-6

# ---- touchdowns ---------------------------------------------------------------------------------
FORWARD = 1  # a forward touchdown (the event record's EV_DIR): the next leg lands
BACKWARD = -1  # a backward one: the wheel rolls back onto its last leg

# ---- outcomes (the values of spinewalk.Outcome) ------------------------------------------------
WALKING, FELL, COLLAPSED, STALLED, LIFTED_OFF, DIVERGED = range(6)
NO_HALF = -1  # no wheel (lift_off_wheel of a run without lift-off)


# ---- causes that are not guards (the negative values of spinewalk.Cause) ------------------------
class EndCause(IntEnum):
    """Why a hybrid run ended when no guard ended it: the negative cause codes (a guard's cause
    is its index G_*). The values are stored in results: never renumber."""

    T_END = -1  # reached t_end
    SOLVER = -2  # integrator failure: step size underflow, too many steps, non-finite state
    EVENTS_FULL = -3  # more touchdowns than the event buffer holds
    FRONT_STEPS = -4  # stopped after the requested number of front steps (the return map: done)
    INTERRUPTED = -5  # SIGINT (Ctrl-C) arrived during the run
    NO_REAR_TOUCHDOWN = -6  # the return map's border rule waited for a rear touchdown in vain


# ---- event record columns ----------------------------------------------------------------------
EV_T = 0
EV_WHEEL = 1
EV_DIR = 2
EV_Y_BEFORE = 3  # 9 columns
EV_Y_AFTER = 12  # 9 columns
EV_FEET_BEFORE = 21  # 4 columns
EV_FEET_AFTER = 25  # 4 columns
EV_KE_LOSS = 29
EV_OLD_FOOT_VN = 30  # normal velocity of the leaving foot just after impact (> 0: it leaves)
EV_IMPULSE_N = 31  # normal impulse of the ground on the new foot (> 0: it pushes)
EV_IMPULSE_T = 32
EV_WORK_POS = 33  # W+ at the impact [J] (0 for a run that carries no work; no work at impacts)
EV_WORK_NET = 34  # W_net at the impact [J]
EV_COLS = 35
# The multi-column fields as slices, for readers of the records (metrics, Trajectory.events).
EV_Y_BEFORE_COLS = slice(EV_Y_BEFORE, EV_Y_BEFORE + NY)
EV_Y_AFTER_COLS = slice(EV_Y_AFTER, EV_Y_AFTER + NY)
EV_FEET_BEFORE_COLS = slice(EV_FEET_BEFORE, EV_FEET_BEFORE + 4)
EV_FEET_AFTER_COLS = slice(EV_FEET_AFTER, EV_FEET_AFTER + 4)

# ---- columns of the observables (run.observe: one row per time-series sample) ------------------
OBS_TENSION = 0  # 4 columns, in cable order [N]
OBS_NORMAL = 4  # 2 columns (rear, front) [N]
OBS_TANGENTIAL = 6  # 2 columns (rear, front) [N]
OBS_HUB = 8  # 4 columns: x_r, z_r, x_f, z_f of the hubs [m]
OBS_HUB_X = (OBS_HUB, OBS_HUB + 2)  # by half
OBS_HUB_Z = (OBS_HUB + 1, OBS_HUB + 3)
OBS_KINETIC, OBS_GRAVITY, OBS_ELASTIC = 12, 13, 14  # energies [J]
OBS_STROKE = 15  # 4 columns, actuator strokes u_j [m]
OBS_STROKE_RATE = 19  # 4 columns, du_j/dt [m/s]
OBS_POWER = 23  # 4 columns, actuator powers P_j = -F_j du_j/dt [W]
OBS_TORQUE = 27  # 2 columns (rear, front), hinge torques tau_i on the rods [N m]
OBS_HINGE_POWER = 29  # 2 columns (rear, front), hinge powers tau_i (dgamma_i - dtheta_i) [W]
N_OBS = 31

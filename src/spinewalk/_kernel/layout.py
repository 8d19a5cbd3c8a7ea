"""Layout of the arrays the compiled kernels share (docs/model.md): the packed model vector and
run-state array (``Packed``), the state ``y``, guard indices, outcome codes and event-record
columns.

State ``y`` (reduced coordinates: each half's stance foot is fixed and lives in ``p.data``)::

    [theta_r, gamma_r, theta_f, gamma_f, dtheta_r, dgamma_r, dtheta_f, dgamma_f, E_damp]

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
"""

from typing import NamedTuple

import numpy as np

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
P_SIZE = 54
N_CABLES = 4
N_ACTUATORS = 6  # the 4 cable actuators, then the 2 hinge torques (rear, front)
HINGE = 4  # actuator index of the rear hinge (the front one is HINGE + 1)

# Run-state array
D_FEET = 0  # x_r, z_r, x_f, z_f of the stance feet [m]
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
D_SIZE = 18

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

NY = 9
Y_DAMP = 8  # E_damp, the energy the cables dissipated [J]
Y_WORK = 9  # first W_j = int P_j dt, a driven actuator's net work [J] (driven runs only)
NY_MAX = NY + N_ACTUATORS  # a driven state has NY < len(y) <= NY_MAX components
REAR = 0
FRONT = 1

# Cables, in the paper's order S_a -> S_b -> S_c -> S_d -> S_a with S_a = T_f (docs/model.md):
# 1: T_f - T_r (top), 2: T_r - A_f (front side), 3: A_f - A_r (bottom), 4: A_r - T_f (rear side).
CABLE_NAMES = ("top", "front_side", "bottom", "rear_side")

# ---- guards ------------------------------------------------------------------------------------
G_TOUCH_R, G_TOUCH_F = 0, 1  # forward touchdown, rising
G_BACK_R, G_BACK_F = 2, 3  # backward touchdown, falling
G_FALL_R, G_FALL_F = 4, 5  # rod top height above the ground, falling
G_COLLAPSE = 6  # 6..9: the X crossing leaves (a, L) on a rod, falling
G_LIFT_R, G_LIFT_F = 10, 11  # normal force, falling
G_RUNAWAY = 12  # rate margin, falling
G_STALL_R, G_STALL_F = 13, 14  # time left before a stall, falling
# Switches of tension-only cables, watched for those cables only: the force jumps (by c dD/dt)
# when a cable turns taut (G_SLACK: stretch D - l_n) and kinks where damping would make a taut
# cable push (G_CLIP: k (D - l_n) + c dD/dt). The integrator steps to each switch. In a locked
# regime (D_REGIME) both are signed to be > 0 while the regime's law holds and are watched with
# direction LOCKED (falling, a start at exactly 0 included); free, they are raw and watched
# either way.
G_SLACK = 15  # 15..18
G_CLIP = 19  # 19..22
# Turning points of each actuator's stroke, du_j/dt = 0, watched either way in driven runs (for the
# cables with a nonzero amplitude). The positive work sums max(P_j, 0) with P_j = -F_j du_j/dt,
# whose sign changes where F_j = 0 (the G_CLIP guard k (D - l) + c (dD/dt - du/dt), or a slack
# switch) or du_j/dt = 0 (this guard); the run loop closes each sign-definite stretch of W_j at
# these events (D_WORK_*). Watching the two factors apart locates a short lobe of P_j between a
# zero of each, which one guard on P_j would miss when a step spans both.
G_STROKE_TURN = 23  # 23..26
# The same for the hinge torques (rear, front), watched either way for the driven hinges (nonzero
# amplitude): the hinge power tau_i (dgamma_i/dt - dtheta_i/dt) changes sign where the torque
# tau_i = 0 (G_HINGE_TORQUE) or the rod's rate relative to its wheel is 0 (G_HINGE_TURN).
G_HINGE_TORQUE = 27  # 27..28
G_HINGE_TURN = 29  # 29..30
G_SLOW_R, G_SLOW_F = 31, 32  # time left before a step's mean speed is below stall_speed, falling
# The end of the ramp-in, t_ramp - t, falling, watched in driven runs with t_ramp > 0: the ramp's
# second derivative jumps there (from -pi^2 / (2 t_ramp^2) to 0), so the strokes' accelerations
# do, and a step across it loses its order; the run steps to it and goes on.
G_RAMP = 33
N_GUARDS = 34
GUARD_DIRECTION = np.array([1, 1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1,
                            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -1, -1, -1])
# A cable switching again this soon after its last switch is chattering (sliding along D = l_n):
# its guard is then switched off until the next touchdown, and the step-size control takes over.
CHATTER_S = 1e-6

# ---- outcomes (the values of spinewalk.Outcome) ------------------------------------------------
WALKING, FELL, COLLAPSED, STALLED, LIFTED_OFF, DIVERGED = range(6)

# ---- causes that are not guards (the negative values of spinewalk.Cause) ------------------------
CAUSE_T_END = -1  # reached t_end
CAUSE_SOLVER = -2  # integrator failure: step size underflow, too many steps, non-finite state
CAUSE_EVENTS_FULL = -3  # more touchdowns than the event buffer holds
CAUSE_FRONT_STEPS = -4  # stopped after the requested number of front steps
CAUSE_INTERRUPTED = -5  # SIGINT (Ctrl-C) arrived during the run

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
OBS_KINETIC, OBS_GRAVITY, OBS_ELASTIC = 12, 13, 14  # energies [J]
OBS_STROKE = 15  # 4 columns, actuator strokes u_j [m]
OBS_STROKE_RATE = 19  # 4 columns, du_j/dt [m/s]
OBS_POWER = 23  # 4 columns, actuator powers P_j = -F_j du_j/dt [W]
OBS_TORQUE = 27  # 2 columns (rear, front), hinge torques tau_i on the rods [N m]
OBS_HINGE_POWER = 29  # 2 columns (rear, front), hinge powers tau_i (dgamma_i - dtheta_i) [W]
N_OBS = 31

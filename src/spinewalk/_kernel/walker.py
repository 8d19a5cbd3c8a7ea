"""Stance dynamics of the walker: kinematics, cable and hinge actuators, cables, Lagrange equations,
ground reactions, energy (paper Eq. 1-15; docs/model.md, "Actuated spine" for the strokes and
the hinge torques)."""

import numpy as np
from numba import njit

from . import _startup  # noqa: F401  (before the first compiled call: see _startup)
from .ground import stance_normal
from .layout import (
    CABLE_TENSION_ONLY,
    CONTROL_NONE,
    CONTROL_SINE,
    D_ALARM,
    D_FB_CLOCK,
    D_FB_DT,
    D_FB_FROM,
    D_FB_T0,
    D_FB_TO,
    D_FOOT_X,
    D_FOOT_Z,
    D_REGIME,
    D_WORK_BASE,
    D_WORK_POS,
    DGA_F,
    DGA_R,
    DGAMMA,
    DTH_F,
    DTH_R,
    DTHETA,
    EX_A,
    EX_C,
    EX_COS_PSI,
    EX_HALF_P,
    EX_HALF_Q,
    EX_K,
    EX_LAW,
    EX_LN,
    EX_S_P,
    EX_S_Q,
    EX_SIN_PSI,
    EXTRA_SIZE,
    FB_HOLD,
    FB_OFF,
    FB_PHASE,
    FRONT,
    GA_F,
    GA_R,
    GAMMA,
    HINGE,
    N_ACTUATORS,
    N_CABLES,
    N_FB,
    N_HALVES,
    NY,
    NY_MAX,
    P_A,
    P_ALPHA0,
    P_AMP,
    P_CABLE,
    P_CABLE_C,
    P_CABLE_K,
    P_CABLE_LAW,
    P_CONTROL,
    P_COS_PSI,
    P_COS_PSI_T,
    P_EXTRA,
    P_EXTRA_WORK,
    P_FREQ,
    P_G,
    P_HUB_I,
    P_L,
    P_LN,
    P_MASS,
    P_N_EXTRA,
    P_PHI,
    P_PSI,
    P_PSI_T,
    P_R,
    P_ROD_I,
    P_ROD_LC,
    P_ROD_M,
    P_SIN_PSI,
    P_SIN_PSI_T,
    P_T_RAMP,
    P_TORQUE,
    P_WORK_INDEX,
    REAR,
    REGIME_CLIPPED,
    REGIME_FREE,
    REGIME_SLACK,
    REGIME_TAUT,
    TH_F,
    TH_R,
    THETA,
    Y_DAMP,
)

TWO_PI = 2.0 * np.pi


@njit(cache=True)
def half_kinematics(y, p, half):
    """sin/cos of a half's angles, its hub position and hub velocity."""
    th = y[THETA[half]]
    ga = y[GAMMA[half]]
    om = y[DTHETA[half]]
    R = p.model[P_R]
    st, ct = np.sin(th), np.cos(th)
    sg, cg = np.sin(ga), np.cos(ga)
    hx = p.data[D_FOOT_X[half]] + R * st
    hz = p.data[D_FOOT_Z[half]] + R * ct
    return st, ct, sg, cg, hx, hz, R * om * ct, -R * om * st


@njit(cache=True)
def point(y, p, half, s):
    """Position and velocity of the point at distance s along upper body ``half``."""
    st, ct, sg, cg, hx, hz, hvx, hvz = half_kinematics(y, p, half)
    nu = y[DGAMMA[half]]
    return hx + s * sg, hz + s * cg, hvx + s * nu * cg, hvz - s * nu * sg


@njit(cache=True)
def cable_tension(stretch, Ddot, k, c, mode, regime):
    """Paper Eq. 14 with the actuated natural length l = l_n + u: F = k (D - l) + c (dD/dt - du/dt)
    from ``stretch`` = D - l and ``Ddot`` = dD/dt - du/dt; tension-only cables neither push nor damp
    when slack. A tension-only cable in a locked ``regime`` (layout.D_REGIME) follows that regime's
    law whatever the state: slack and clipped give 0, taut the linear force; REGIME_FREE applies
    max(F, 0) and the slack rule here.

    Comparisons look at ``.real`` so that the function also takes complex arguments (complex-step
    derivatives, ``_kernel.variational``); for floats it is the same function."""
    if mode == CABLE_TENSION_ONLY:
        if regime == REGIME_TAUT:
            return k * stretch + c * Ddot
        if regime != REGIME_FREE:
            return 0.0
        if stretch.real <= 0.0:
            return 0.0
        F = k * stretch + c * Ddot
        if F.real <= 0.0:
            return 0.0
        return F
    return k * stretch + c * Ddot


@njit(cache=True)
def elastic_energy(stretch, k, mode):
    if mode == CABLE_TENSION_ONLY and stretch <= 0.0:
        return 0.0
    return 0.5 * k * stretch * stretch


@njit(cache=True)
def ramp(t, t_ramp):
    """The ramp-in r(t) = (1 - cos(pi t / t_ramp)) / 2 before t_ramp, 1 after, and dr/dt."""
    if t_ramp <= 0.0 or t >= t_ramp:
        return 1.0, 0.0
    w = np.pi / t_ramp
    return 0.5 * (1.0 - np.cos(w * t)), 0.5 * w * np.sin(w * t)


@njit(cache=True)
def strokes(t, y, p):
    """The actuator strokes u_j [m] and their rates du_j/dt [m/s], in cable order (docs/model.md,
    "Actuated spine"): ``sine`` A_j sin(2 pi f t + psi_j), ``phase`` A_j sin(2 pi s + psi_j) with the
    gait phase s = (theta_f - (phi - alpha0)) / (2 alpha0), both times the ramp r(t)."""
    u, du, tau = actuators(t, y, p)
    return u, du


@njit(cache=True)
def actuators(t, y, p):
    """What the controller sets at (t, y): the strokes u_j [m] and rates du_j/dt [m/s] in cable
    order (:func:`strokes`), and the hinge torques (tau_r, tau_f) [N m] on the rods from their
    wheels, r(t) T_i sin(arg + psi_T,i) with the strokes' clock ``arg`` (docs/model.md, "Hinge
    torques").

    Complex-step safe: the phase controller's strokes and torques follow y (theta_f, dtheta_f), so
    the variational Jacobian sees them. A zero amplitude gives exactly +0.0, and every stroke and
    torque ends in ``+ 0.0``, which turns a -0.0 (e.g. r = 0 at t = 0) into +0.0: then
    D - l_n - u, dD/dt - du/dt and Q + tau are D - l_n, dD/dt and Q to the bit, and a
    zero-amplitude walker is the passive one exactly."""
    zero = 0.0 * y[TH_F] + 0.0  # 0 of y's type (float, or complex under complex steps)
    if p.model[P_CONTROL] == CONTROL_NONE:
        return (zero, zero, zero, zero), (zero, zero, zero, zero), (zero, zero)
    sa, ca, rate, r, dr = controller_clock(t, y, p, zero)
    m = p.model
    d = p.data
    A0, A1, A2, A3 = m[P_AMP], m[P_AMP + 1], m[P_AMP + 2], m[P_AMP + 3]
    T0, T1 = m[P_TORQUE], m[P_TORQUE + 1]
    clock = d[D_FB_CLOCK]
    if clock == FB_HOLD:
        # Constant amplitude corrections over this step (:func:`memory_mode`): the phase
        # controller's strokes with the corrected amplitudes (the blend's numbers, at no cost).
        A0, A1 = A0 + d[D_FB_FROM], A1 + d[D_FB_FROM + 1]
        A2, A3 = A2 + d[D_FB_FROM + 2], A3 + d[D_FB_FROM + 3]
        T0, T1 = T0 + d[D_FB_FROM + HINGE], T1 + d[D_FB_FROM + HINGE + 1]
    elif clock != FB_OFF:
        return _feedback_actuators(t, y, p, sa, ca, rate, r, dr, zero)
    u0, du0 = _stroke(sa, ca, rate, r, dr, A0, m[P_SIN_PSI], m[P_COS_PSI], zero)
    u1, du1 = _stroke(sa, ca, rate, r, dr, A1, m[P_SIN_PSI + 1], m[P_COS_PSI + 1], zero)
    u2, du2 = _stroke(sa, ca, rate, r, dr, A2, m[P_SIN_PSI + 2], m[P_COS_PSI + 2], zero)
    u3, du3 = _stroke(sa, ca, rate, r, dr, A3, m[P_SIN_PSI + 3], m[P_COS_PSI + 3], zero)
    tr = _torque(sa, ca, r, T0, m[P_SIN_PSI_T], m[P_COS_PSI_T], zero)
    tf = _torque(sa, ca, r, T1, m[P_SIN_PSI_T + 1], m[P_COS_PSI_T + 1], zero)
    return (u0, u1, u2, u3), (du0, du1, du2, du3), (tr, tf)


@njit(cache=True, inline='always')
def controller_clock(t, y, p, zero):
    """The clock of a controller's strokes and torques at (t, y): (sin arg, cos arg, d arg/dt,
    r, dr/dt) with ``arg`` = 2 pi f t (``sine``) or 2 pi s, s the gait phase (``phase``), and the
    ramp r(t) (:func:`ramp`); ``zero`` is 0 of y's type. Not for CONTROL_NONE."""
    r, dr = ramp(t, p.model[P_T_RAMP])
    if p.model[P_CONTROL] == CONTROL_SINE:
        w = TWO_PI * p.model[P_FREQ]
        arg = w * t + zero
        rate = w + zero
    else:  # CONTROL_PHASE
        alpha0 = p.model[P_ALPHA0]
        arg = TWO_PI * (y[TH_F] - (p.model[P_PHI] - alpha0)) / (2.0 * alpha0)
        rate = TWO_PI * y[DTH_F] / (2.0 * alpha0)
    return np.sin(arg), np.cos(arg), rate, r, dr


@njit(cache=True, inline='always')
def blend(t, y, p):
    """The feedback memory's blend (layout.D_FB_*): b(sigma) = (1 - cos(pi sigma)) / 2 with sigma
    clipped to [0, 1], and db/dt. sigma is the gait phase s (FB_PHASE; its rate follows
    dtheta_f) or (t - t0) / dt over a control interval (FB_TIME). Complex-step safe."""
    if p.data[D_FB_CLOCK] == FB_PHASE:
        alpha0 = p.model[P_ALPHA0]
        sigma = (y[TH_F] - (p.model[P_PHI] - alpha0)) / (2.0 * alpha0)
        dsigma = y[DTH_F] / (2.0 * alpha0)
    else:
        sigma = (t - p.data[D_FB_T0]) / p.data[D_FB_DT] + 0.0 * y[TH_F]
        dsigma = 1.0 / p.data[D_FB_DT] + 0.0 * y[TH_F]
    if sigma.real <= 0.0:
        return 0.0 * sigma, 0.0 * sigma
    if sigma.real >= 1.0:
        return 1.0 + 0.0 * sigma, 0.0 * sigma
    return 0.5 * (1.0 - np.cos(np.pi * sigma)), 0.5 * np.pi * np.sin(np.pi * sigma) * dsigma


@njit(cache=True)
def memory_mode(data, clock):
    """What the strokes do with the feedback memory held in the run state ``data``
    (layout.D_FB_*), for D_FB_CLOCK: FB_OFF where every correction is 0 at both ends (the phase
    controller's strokes, by its own code), FB_HOLD where no correction changes over the step and
    no phase is corrected (the phase controller's strokes with the corrected amplitudes), else
    ``clock`` (FB_PHASE or FB_TIME: the blend). The memory stays as it is over a step, so whoever
    writes it decides this once, not each right-hand side."""
    moves = False
    phases = False
    zero = True
    for j in range(N_FB):
        a0 = data[D_FB_FROM + j]
        a1 = data[D_FB_TO + j]
        if a0 != a1:
            moves = True
        if a0 != 0.0 or a1 != 0.0:
            zero = False
            if j >= N_ACTUATORS:
                phases = True
    if zero:
        return FB_OFF
    if not moves and not phases:
        return FB_HOLD
    return clock


@njit(cache=True, inline='always')
def _feedback_actuators(t, y, p, sa, ca, rate, r, dr, zero):
    """:func:`actuators` of a phase controller with step-to-step feedback whose corrections
    blend over the step (layout.D_FB_*, FB_PHASE or FB_TIME): each actuator's amplitude
    A_j + a_j(sigma) and phase psi_j + e_j(sigma), a_j and e_j blending from the memory's
    D_FB_FROM to its D_FB_TO values with :func:`blend`. With every correction 0 the
    strokes and torques are the phase controller's to the bit (A_j + 0 = A_j, and the phases'
    precomputed sines are used while a phase correction is 0 at both ends); whoever writes the
    memory sets D_FB_CLOCK by :func:`memory_mode`: FB_OFF while every correction is 0 and FB_HOLD
    while the corrections are constant amplitudes, which :func:`actuators` computes without this
    path's cost."""
    m = p.model
    b, db = blend(t, y, p)
    u0, du0 = _fed(p, 0, m[P_AMP], m[P_PSI], m[P_SIN_PSI], m[P_COS_PSI], sa, ca, rate, r, dr, b, db, zero)
    u1, du1 = _fed(p, 1, m[P_AMP + 1], m[P_PSI + 1], m[P_SIN_PSI + 1], m[P_COS_PSI + 1], sa, ca, rate, r, dr, b, db, zero)
    u2, du2 = _fed(p, 2, m[P_AMP + 2], m[P_PSI + 2], m[P_SIN_PSI + 2], m[P_COS_PSI + 2], sa, ca, rate, r, dr, b, db, zero)
    u3, du3 = _fed(p, 3, m[P_AMP + 3], m[P_PSI + 3], m[P_SIN_PSI + 3], m[P_COS_PSI + 3], sa, ca, rate, r, dr, b, db, zero)
    tr, _ = _fed(p, HINGE, m[P_TORQUE], m[P_PSI_T], m[P_SIN_PSI_T], m[P_COS_PSI_T], sa, ca, rate, r, dr, b, db, zero)
    tf, _ = _fed(p, HINGE + 1, m[P_TORQUE + 1], m[P_PSI_T + 1], m[P_SIN_PSI_T + 1], m[P_COS_PSI_T + 1], sa, ca, rate, r, dr, b, db, zero)
    return (u0, u1, u2, u3), (du0, du1, du2, du3), (tr, tf)


@njit(cache=True, inline='always')
def _fed(p, j, nominal, psi, sin_psi, cos_psi, sa, ca, rate, r, dr, b, db, zero):
    """Actuator j's output r (A + a(b)) sin(arg + psi + e(b)) and its rate (its rate is unused
    for a hinge); exactly +0 for an actuator that neither the phase controller nor the memory
    drives."""
    d = p.data
    a0 = d[D_FB_FROM + j]
    a1 = d[D_FB_TO + j]
    e0 = d[D_FB_FROM + N_ACTUATORS + j]
    e1 = d[D_FB_TO + N_ACTUATORS + j]
    if nominal == 0.0 and a0 == 0.0 and a1 == 0.0:
        return zero, zero
    amp = nominal + (a0 + (a1 - a0) * b)
    damp = (a1 - a0) * db
    dpsi = zero
    if e0 != 0.0 or e1 != 0.0:
        phase = psi + (e0 + (e1 - e0) * b)
        sin_psi = np.sin(phase)
        cos_psi = np.cos(phase)
        dpsi = (e1 - e0) * db
    sv = sa * cos_psi + ca * sin_psi  # sin(arg + psi)
    cv = ca * cos_psi - sa * sin_psi  # cos(arg + psi)
    return r * amp * sv + 0.0, (dr * amp * sv + r * damp * sv + r * amp * cv * (rate + dpsi)) + 0.0


@njit(cache=True)
def _torque(sa, ca, r, T, sin_psi, cos_psi, zero):
    """tau = r T sin(arg + psi) from sin(arg), cos(arg); exactly +0 for T = 0."""
    if T == 0.0:
        return zero
    return r * T * (sa * cos_psi + ca * sin_psi) + 0.0


@njit(cache=True)
def _stroke(sa, ca, rate, r, dr, A, sin_psi, cos_psi, zero):
    """(u, du/dt) = r A sin(arg + psi) and its rate, from sin(arg), cos(arg) and ``rate`` =
    d arg / dt (sin(arg + psi) = sin(arg) cos(psi) + cos(arg) sin(psi)); exactly +0 for A = 0."""
    if A == 0.0:
        return zero, zero
    s = sa * cos_psi + ca * sin_psi
    c = ca * cos_psi - sa * sin_psi
    return r * A * s + 0.0, (dr * A * s + r * A * c * rate) + 0.0


@njit(cache=True, inline='always')
def cable(P, Q, ln, u, du, law, regime):
    """One cable from P to Q (paper Eq. 11-15), each end given as (x, z, vx, vz), with natural
    length ln + u (stroke u, rate du), force law ``law`` = (k, c, mode) and ``regime``
    (:func:`cable_tension`): (tension, ux, uz, dissipated power, stretch D - ln - u, stretch rate
    dD/dt - du/dt). The dissipated power is (F - k s) ds/dt: c (ds/dt)^2 taut, -k s ds/dt clipped
    (the elastic energy a clipped cable gives up without doing work), 0 slack."""
    xp, zp, vxp, vzp = P
    xq, zq, vxq, vzq = Q
    k, c, mode = law
    dx = xq - xp
    dz = zq - zp
    D = np.sqrt(dx * dx + dz * dz)
    ux = dx / D
    uz = dz / D
    Ddot = (vxq - vxp) * ux + (vzq - vzp) * uz - du
    stretch = D - ln - u
    F = cable_tension(stretch, Ddot, k, c, mode, regime)
    if mode == CABLE_TENSION_ONLY and (regime == REGIME_SLACK
                                       or (regime == REGIME_FREE and stretch.real <= 0.0)):
        power = 0.0
    else:
        power = (F - k * stretch) * Ddot  # c Ddot^2 for a linear cable
    return F, ux, uz, power, stretch, Ddot


@njit(cache=True)
def mechanics(t, y, p):
    """Stance dynamics (paper Eq. 1-15 in reduced coordinates, docs/model.md) at time t.

    Returns (acc, tension, force_r, force_f, power): the angular accelerations
    (ddtheta_r, ddgamma_r, ddtheta_f, ddgamma_f), the four cable tensions, the total cable force
    (Fx, Fz) on each half and the power dissipated in the cables.
    """
    acc, tension, force_r, force_f, power, stretch, rate = mechanics_full(t, y, p)
    return acc, tension, force_r, force_f, power


@njit(cache=True)
def mechanics_full(t, y, p):
    """:func:`mechanics`, plus each cable's stretch D - l_n - u and stretch rate dD/dt - du/dt,
    with the controller's strokes u and hinge torques at (t, y)."""
    u, du, tau = actuators(t, y, p)
    return mechanics_driven(t, y, p, u, du, tau)


@njit(cache=True)
def mechanics_driven(t, y, p, u, du, tau):
    """:func:`mechanics_full` with given strokes ``u`` [m] and rates ``du`` [m/s] (cable order)
    and hinge torques ``tau`` = (tau_r, tau_f) [N m] on the rods from their wheels; the extra
    cables' strokes are the controller's at (t, y) (:func:`extra_stroke`)."""
    return mechanics_work(t, y, p, u, du, tau)[:7]


@njit(cache=True)
def mechanics_work(t, y, p, u, du, tau):
    """:func:`mechanics_driven`, and the driven extra cables' powers (sum_j P_j,
    sum_j max(P_j, 0)) with P_j = -F_j du_j/dt (zeros without extra cables).

    A hinge torque is internal to its half: virtual work tau (d gamma - d theta), so it adds
    +tau to Q_gamma and -tau to Q_theta (docs/model.md, "Hinge torques"); a couple adds no force,
    so the ground reaction takes it through the accelerations only."""
    m = p.model
    R = p.model[P_R]
    L = p.model[P_L]
    a = p.model[P_A]
    str_, ctr, sgr, cgr, hxr, hzr, hvxr, hvzr = half_kinematics(y, p, REAR)
    stf, ctf, sgf, cgf, hxf, hzf, hvxf, hvzf = half_kinematics(y, p, FRONT)
    nur = y[DGA_R]
    nuf = y[DGA_F]
    # Cable points: A at s = a, T at s = L on each rod.
    Arx, Arz = hxr + a * sgr, hzr + a * cgr
    Arvx, Arvz = hvxr + a * nur * cgr, hvzr - a * nur * sgr
    Trx, Trz = hxr + L * sgr, hzr + L * cgr
    Trvx, Trvz = hvxr + L * nur * cgr, hvzr - L * nur * sgr
    Afx, Afz = hxf + a * sgf, hzf + a * cgf
    Afvx, Afvz = hvxf + a * nuf * cgf, hvzf - a * nuf * sgf
    Tfx, Tfz = hxf + L * sgf, hzf + L * cgf
    Tfvx, Tfvz = hvxf + L * nuf * cgf, hvzf - L * nuf * sgf
    Ar = (Arx, Arz, Arvx, Arvz)
    Tr = (Trx, Trz, Trvx, Trvz)
    Af = (Afx, Afz, Afvx, Afvz)
    Tf = (Tfx, Tfz, Tfvx, Tfvz)
    F1, u1x, u1z, w1, s1, r1 = cable(Tf, Tr, m[P_LN], u[0], du[0], cable_law(p, 0), p.data[D_REGIME])
    F2, u2x, u2z, w2, s2, r2 = cable(Tr, Af, m[P_LN + 1], u[1], du[1], cable_law(p, 1), p.data[D_REGIME + 1])
    F3, u3x, u3z, w3, s3, r3 = cable(Af, Ar, m[P_LN + 2], u[2], du[2], cable_law(p, 2), p.data[D_REGIME + 2])
    F4, u4x, u4z, w4, s4, r4 = cable(Ar, Tf, m[P_LN + 3], u[3], du[3], cable_law(p, 3), p.data[D_REGIME + 3])
    if m[P_CABLE] == CABLE_TENSION_ONLY:
        _watch_laws(p, (s1, s2, s3, s4), (r1, r2, r3, r4))
    # Each cable pulls its first end towards the second (+F u) and the second back (-F u).
    fTrx = -F1 * u1x + F2 * u2x
    fTrz = -F1 * u1z + F2 * u2z
    fArx = -F3 * u3x + F4 * u4x
    fArz = -F3 * u3z + F4 * u4z
    fTfx = F1 * u1x - F4 * u4x
    fTfz = F1 * u1z - F4 * u4z
    fAfx = -F2 * u2x + F3 * u3x
    fAfz = -F2 * u2z + F3 * u3z
    Frx = fTrx + fArx
    Frz = fTrz + fArz
    Ffx = fTfx + fAfx
    Ffz = fTfz + fAfz
    # Generalized forces J^T F (paper Eq. 8-10): hub motion via theta, rod points via gamma.
    # Hinge torques: -tau on the wheel's angle, +tau on the rod's.
    Qthr = R * (Frx * ctr - Frz * str_) - tau[0]
    Qgar = L * (fTrx * cgr - fTrz * sgr) + a * (fArx * cgr - fArz * sgr) + tau[0]
    Qthf = R * (Ffx * ctf - Ffz * stf) - tau[1]
    Qgaf = L * (fTfx * cgf - fTfz * sgf) + a * (fAfx * cgf - fAfz * sgf) + tau[1]
    power = w1 + w2 + w3 + w4
    extra_work = (0.0 * power, 0.0 * power)
    if m[P_N_EXTRA] > 0.0:  # the extra cables' pulls, on top of the four's (none: the paper's spine)
        rear = (str_, ctr, sgr, cgr, hxr, hzr, hvxr, hvzr, nur)
        front = (stf, ctf, sgf, cgf, hxf, hzf, hvxf, hvzf, nuf)
        ex = _extra_forces(p, rear, front, extra_clock(t, y, p))
        Frx += ex[0]
        Frz += ex[1]
        Qthr += ex[2]
        Qgar += ex[3]
        Ffx += ex[4]
        Ffz += ex[5]
        Qthf += ex[6]
        Qgaf += ex[7]
        power += ex[8]
        extra_work = (ex[9], ex[10])

    g = m[P_G]
    ar_th, ar_ga = _half_acc((y[TH_R], y[GA_R], y[DTH_R], y[DGA_R]), str_, sgr, Qthr, Qgar,
                             half_inertia_terms(p, REAR, g))
    af_th, af_ga = _half_acc((y[TH_F], y[GA_F], y[DTH_F], y[DGA_F]), stf, sgf, Qthf, Qgaf,
                             half_inertia_terms(p, FRONT, g))
    return ((ar_th, ar_ga, af_th, af_ga), (F1, F2, F3, F4), (Frx, Frz), (Ffx, Ffz),
            power, (s1, s2, s3, s4), (r1, r2, r3, r4), extra_work)


@njit(cache=True, inline='always')
def cable_law(p, j):
    """Cable j's force law (k, c, mode) of the four (cable order; docs/model.md, General spine)."""
    return p.model[P_CABLE_K + j], p.model[P_CABLE_C + j], p.model[P_CABLE_LAW + j]


@njit(cache=True, inline='always')
def half_inertia_terms(p, half, g):
    """What :func:`_half_acc` needs of ``half``'s bodies: (M11, M22, m_l R l_c, M g R, m_l g l_c)
    with M = m + m_l, M11 = M R^2 + I, M22 = m_l l_c^2 + I_l."""
    m = p.model
    R = m[P_R]
    ml = m[P_ROD_M[half]]
    lc = m[P_ROD_LC[half]]
    Mt = m[P_MASS[half]] + ml
    return (Mt * R * R + m[P_HUB_I[half]], ml * lc * lc + m[P_ROD_I[half]], ml * R * lc,
            Mt * g * R, ml * g * lc)


@njit(cache=True, inline='always')
def extra_record(p, j):
    """Where extra cable j's record starts in the model vector (layout.EX_*)."""
    return int(p.model[P_EXTRA]) + j * EXTRA_SIZE


@njit(cache=True, inline='always')
def _end_point(kin, s):
    """Position, velocity and Jacobian rows of the point at s on a rod from its half's
    kinematics ``kin`` = (sin, cos of theta and gamma, hub, hub velocity, dgamma/dt)."""
    st, ct, sg, cg, hx, hz, hvx, hvz, nu = kin
    return (hx + s * sg, hz + s * cg, hvx + s * nu * cg, hvz - s * nu * sg)


@njit(cache=True, inline='always')
def extra_clock(t, y, p):
    """What the extra cables' strokes read (:func:`extra_stroke`): the controller's clock
    (:func:`controller_clock`) when an extra cable is driven (P_EXTRA_WORK >= 0), else zeros,
    and 0 of y's type last. Extra cables are open loop: a feedback controller's corrections
    (D_FB_*) act on the four cables and the hinges only."""
    zero = 0.0 * y[TH_F] + 0.0
    if p.model[P_EXTRA_WORK] < 0.0:
        return zero, zero, zero, 0.0, 0.0, zero
    sa, ca, rate, r, dr = controller_clock(t, y, p, zero)
    return sa, ca, rate, r, dr, zero


@njit(cache=True, inline='always')
def extra_stroke(p, j, clock):
    """Extra cable j's stroke and rate (u, du/dt), the four cables' rule (:func:`_stroke`) with
    its own amplitude and phase, from the ``clock`` of :func:`extra_clock`; exactly +0 for A = 0."""
    b = extra_record(p, j)
    m = p.model
    sa, ca, rate, r, dr, zero = clock
    return _stroke(sa, ca, rate, r, dr, m[b + EX_A], m[b + EX_SIN_PSI], m[b + EX_COS_PSI], zero)


@njit(cache=True)
def extra_cable(p, j, rear, front, clock):
    """Extra cable j at the halves' kinematics, its stroke from ``clock`` (:func:`extra_clock`):
    (tension, ux, uz, dissipated power, stretch, stretch rate) as :func:`cable`, and its stroke
    rate du/dt; its law is evaluated free (max(F, 0) for a tension-only one)."""
    b = extra_record(p, j)
    m = p.model
    P = _end_point(rear if m[b + EX_HALF_P] == 0.0 else front, m[b + EX_S_P])
    Q = _end_point(rear if m[b + EX_HALF_Q] == 0.0 else front, m[b + EX_S_Q])
    law = (m[b + EX_K], m[b + EX_C], m[b + EX_LAW])
    u, du = extra_stroke(p, j, clock)
    F, ux, uz, w, s, r = cable(P, Q, m[b + EX_LN], u, du, law, REGIME_FREE)
    return F, ux, uz, w, s, r, du


@njit(cache=True)
def _extra_forces(p, rear, front, clock):
    """The extra cables' total pull on each half: (Fx, Fz, Q_theta, Q_gamma) of the rear, the same
    of the front, their dissipated power, and their actuators' powers sum_j P_j and
    sum_j max(P_j, 0) with P_j = -F_j du_j/dt. A pull f at the point s of rod i adds
    R (fx cos theta - fz sin theta) to Q_theta and s (fx cos gamma - fz sin gamma) to Q_gamma
    (the point's Jacobian, docs/model.md). Sums in scalars: no allocation per call."""
    R = p.model[P_R]
    zero = 0.0 * rear[0]
    rfx, rfz, rqt, rqg = zero, zero, zero, zero
    ffx, ffz, fqt, fqg = zero, zero, zero, zero
    power = zero
    work_net = zero
    work_pos = zero
    for j in range(int(p.model[P_N_EXTRA])):
        F, ux, uz, w, s, r, du = extra_cable(p, j, rear, front, clock)
        b = extra_record(p, j)
        power += w
        actuator = -F * du
        work_net += actuator
        if actuator.real > 0.0:
            work_pos += actuator
        for end in range(2):  # +F u on the first end, -F u on the second
            half = p.model[b + EX_HALF_P] if end == 0 else p.model[b + EX_HALF_Q]
            at = p.model[b + EX_S_P] if end == 0 else p.model[b + EX_S_Q]
            sign = 1.0 if end == 0 else -1.0
            fx = sign * F * ux
            fz = sign * F * uz
            if half == 0.0:
                rfx += fx
                rfz += fz
                rqt += R * (fx * rear[1] - fz * rear[0])
                rqg += at * (fx * rear[3] - fz * rear[2])
            else:
                ffx += fx
                ffz += fz
                fqt += R * (fx * front[1] - fz * front[0])
                fqg += at * (fx * front[3] - fz * front[2])
    return rfx, rfz, rqt, rqg, ffx, ffz, fqt, fqg, power, work_net, work_pos


@njit(cache=True)
def cable_guards(s, rate, p, j):
    """Cable j's slack and clip guards from its stretch ``s`` and stretch rate: raw (s and the
    linear force k s + c ds/dt) for a free cable, signed by its locked regime to be > 0 while the
    regime's law holds (layout, G_SLACK; the guards of ``witness``)."""
    force = p.model[P_CABLE_K + j] * s + p.model[P_CABLE_C + j] * rate
    regime = p.data[D_REGIME + j]
    if regime == REGIME_SLACK:
        return -s, 1.0
    if regime == REGIME_CLIPPED:
        return s, -force
    return s, force  # taut, or free


@njit(cache=True)
def _watch_laws(p, stretch, rate):
    """Raise the run state's alarm (layout.D_ALARM) if a locked cable's law does not hold here:
    one of its guards (:func:`cable_guards`) below 0."""
    for j in range(N_CABLES):
        if p.data[D_REGIME + j] == REGIME_FREE:
            continue
        slack, clip = cable_guards(stretch[j].real, rate[j].real, p, j)
        if slack < 0.0 or clip < 0.0:
            p.data[D_ALARM] = 1.0


@njit(cache=True)
def stage_alarm(p):
    """Whether a locked cable's law failed at a state evaluated since the last call (the
    integrator's ``alarm``); clears it."""
    raised = p.data[D_ALARM] != 0.0
    p.data[D_ALARM] = 0.0
    return raised


@njit(cache=True, inline='always')
def _half_acc(q, st, sg, Qth, Qga, inertia):
    """Solve one half's 2x2 mass matrix for (ddtheta, ddgamma) (Lagrange's equations), from its
    (theta, gamma, dtheta, dgamma), sin(theta), sin(gamma), generalized forces and ``inertia`` =
    (M11, M22, m_l R l_c, M g R, m_l g l_c)."""
    th, ga, om, nu = q
    M11, M22, mRl, MgR, mgl = inertia
    cd = np.cos(th - ga)
    sd = np.sin(th - ga)
    M12 = mRl * cd
    r1 = Qth + MgR * st - mRl * sd * nu * nu
    r2 = Qga + mgl * sg + mRl * sd * om * om
    det = M11 * M22 - M12 * M12
    return (M22 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det


@njit(cache=True)
def ground_reaction(y, p, half, acc, force):
    """Force of the ground on the stance foot of ``half`` (paper Eq. 6-7): (normal, tangential).

    The legs are massless, so the foot force is the half's rate of momentum minus gravity and the
    cable force on it; this equals the Lagrange multiplier lambda_c of Eq. 6. Normal is along the
    ground's normal under the foot (sin psi, cos psi), tangential along its downhill direction
    (cos psi, -sin psi): psi = phi on the slope and the step terrain, the local segment's angle on
    a terrain profile (``ground.stance_normal``).
    """
    R = p.model[P_R]
    lc = p.model[P_ROD_LC[half]]
    ml = p.model[P_ROD_M[half]]
    Mt = p.model[P_MASS[half]] + ml
    th = y[THETA[half]]
    ga = y[GAMMA[half]]
    om = y[DTHETA[half]]
    nu = y[DGAMMA[half]]
    ath = acc[THETA[half]]  # the accelerations are in the coordinates' order
    aga = acc[GAMMA[half]]
    ax = Mt * R * (ath * np.cos(th) - om * om * np.sin(th)) + ml * lc * (aga * np.cos(ga) - nu * nu * np.sin(ga))
    az = Mt * R * (-ath * np.sin(th) - om * om * np.cos(th)) + ml * lc * (-aga * np.sin(ga) - nu * nu * np.cos(ga))
    lx = ax - force[0]
    lz = az + Mt * p.model[P_G] - force[1]
    sp, cp = stance_normal(p, half)  # the ground's normal under the foot (sin psi, cos psi)
    return lx * sp + lz * cp, lx * cp - lz * sp


@njit(cache=True)
def rhs(t, y, p, dydt):
    """dy/dt: the rates, accelerations and dissipated power; for a driven state (``carries_work``)
    also each driven actuator's power: P_j = -F_j du_j/dt of a cable, and
    tau_i (dgamma_i/dt - dtheta_i/dt) of a hinge (docs/model.md, "Actuated spine"), and the
    driven extra cables' sum_j P_j and sum_j max(P_j, 0)."""
    u, du, tau = actuators(t, y, p)
    acc, tension, force_r, force_f, power, stretch, rate, extra_work = mechanics_work(
        t, y, p, u, du, tau)
    dydt[TH_R] = y[DTH_R]
    dydt[GA_R] = y[DGA_R]
    dydt[TH_F] = y[DTH_F]
    dydt[GA_F] = y[DGA_F]
    dydt[DTH_R] = acc[TH_R]
    dydt[DGA_R] = acc[GA_R]
    dydt[DTH_F] = acc[TH_F]
    dydt[DGA_F] = acc[GA_F]
    dydt[Y_DAMP] = power
    if carries_work(y):
        for j in range(N_CABLES):
            k = int(p.model[P_WORK_INDEX + j])
            if k >= 0:
                dydt[k] = -tension[j] * du[j]
        for half in range(N_HALVES):
            k = int(p.model[P_WORK_INDEX + HINGE + half])
            if k >= 0:
                dydt[k] = hinge_power(y, tau, half)
        k = int(p.model[P_EXTRA_WORK])
        if k >= 0:  # the driven extra cables' W_x and W_x+
            dydt[k] = extra_work[0]
            dydt[k + 1] = extra_work[1]


@njit(cache=True)
def hinge_power(y, tau, half):
    """Power of ``half``'s hinge torque [W]: tau (dgamma/dt - dtheta/dt), the torque on the rod
    times the rod's rate relative to its wheel."""
    return tau[half] * (y[DGAMMA[half]] - y[DTHETA[half]])


@njit(cache=True)
def carries_work(y):
    """Whether ``y`` is a driven run's state, with the actuators' W_j after the NY components
    (the variational map's augmented states are longer still and carry none)."""
    return NY < y.shape[0] <= NY_MAX


@njit(cache=True)
def positive_work(y, p):
    """W+ = sum_j int max(P_j, 0) dt so far [J], from a driven state and its run state: between
    two events no P_j changes sign, so each W_j - D_WORK_BASE_j is all positive or all negative
    work; the driven extra cables' W_x+ is carried whole. 0 for a state without the work
    quadratures."""
    if not carries_work(y):
        return 0.0
    out = _actuators_positive_work(y, p)
    k = int(p.model[P_EXTRA_WORK])
    if k >= 0:
        out += y[k + 1]
    return out


@njit(cache=True)
def _actuators_positive_work(y, p):
    """The four cables' and the hinges' share of :func:`positive_work`."""
    out = p.data[D_WORK_POS]
    for j in range(N_ACTUATORS):
        k = int(p.model[P_WORK_INDEX + j])
        if k >= 0:
            out += max(y[k] - p.data[D_WORK_BASE + j], 0.0)
    return out


@njit(cache=True)
def net_work(y, p):
    """W_net = sum_j int P_j dt so far [J], from a driven state: its W_j and W_x (0 for a state
    without the work quadratures)."""
    out = 0.0
    if carries_work(y):
        skip = int(p.model[P_EXTRA_WORK]) + 1  # W_x+ (0 when no extra cable is driven)
        for j in range(NY, y.shape[0]):
            if j != skip:
                out += y[j]
    return out


@njit(cache=True)
def close_work(y, p):
    """At an event: move the positive work done since the last one into D_WORK_POS and restart
    each W_j's stretch (the run loop's bookkeeping of W+, see ``layout``)."""
    if not carries_work(y):
        return
    p.data[D_WORK_POS] = _actuators_positive_work(y, p)
    for j in range(N_ACTUATORS):
        k = int(p.model[P_WORK_INDEX + j])
        if k >= 0:
            p.data[D_WORK_BASE + j] = y[k]


@njit(cache=True)
def cable_lengths(y, p):
    """Current lengths of the four cables, in cable order."""
    L = p.model[P_L]
    a = p.model[P_A]
    out = np.empty(N_CABLES)
    xTr, zTr, _, _ = point(y, p, REAR, L)
    xAr, zAr, _, _ = point(y, p, REAR, a)
    xTf, zTf, _, _ = point(y, p, FRONT, L)
    xAf, zAf, _, _ = point(y, p, FRONT, a)
    out[0] = np.hypot(xTr - xTf, zTr - zTf)
    out[1] = np.hypot(xAf - xTr, zAf - zTr)
    out[2] = np.hypot(xAr - xAf, zAr - zAf)
    out[3] = np.hypot(xTf - xAr, zTf - zAr)
    return out


@njit(cache=True)
def kinetic_gravity(y, p):
    """(kinetic, gravitational) energy in J; heights are absolute (z up)."""
    R = p.model[P_R]
    g = p.model[P_G]
    kinetic = 0.0
    gravity = 0.0
    for half in range(N_HALVES):
        M11, M22, mRl, MgR, mgl = half_inertia_terms(p, half, g)
        ml = p.model[P_ROD_M[half]]
        lc = p.model[P_ROD_LC[half]]
        Mt = p.model[P_MASS[half]] + ml
        th = y[THETA[half]]
        ga = y[GAMMA[half]]
        om = y[DTHETA[half]]
        nu = y[DGAMMA[half]]
        M12 = mRl * np.cos(th - ga)
        kinetic += 0.5 * M11 * om * om + M12 * om * nu + 0.5 * M22 * nu * nu
        z_hub = p.data[D_FOOT_Z[half]] + R * np.cos(th)
        gravity += g * (Mt * z_hub + ml * lc * np.cos(ga))
    return kinetic, gravity


@njit(cache=True)
def energy(t, y, p):
    """(kinetic, gravitational, elastic) energy in J at time t; heights are absolute (z up); the
    elastic energy is 1/2 k (D - l_n - u)^2 with the strokes u at (t, y), the extra cables' too."""
    kinetic, gravity = kinetic_gravity(y, p)
    u, du = strokes(t, y, p)
    elastic = 0.0
    D = cable_lengths(y, p)
    for j in range(N_CABLES):
        k, c, mode = cable_law(p, j)
        elastic += elastic_energy(D[j] - p.model[P_LN + j] - u[j], k, mode)
    n_extra = int(p.model[P_N_EXTRA])
    if n_extra > 0:
        lengths = extra_lengths(y, p)
        clock = extra_clock(t, y, p)
        for j in range(n_extra):
            b = extra_record(p, j)
            s = lengths[j] - p.model[b + EX_LN] - extra_stroke(p, j, clock)[0]
            elastic += elastic_energy(s, p.model[b + EX_K], p.model[b + EX_LAW])
    return kinetic, gravity, elastic


@njit(cache=True)
def _kinematics(y, p, half):
    """``half``'s kinematics as :func:`extra_cable` takes them."""
    st, ct, sg, cg, hx, hz, hvx, hvz = half_kinematics(y, p, half)
    return st, ct, sg, cg, hx, hz, hvx, hvz, y[DGAMMA[half]]


@njit(cache=True)
def extra_lengths(y, p):
    """Current lengths of the extra cables [m], in their order."""
    n = int(p.model[P_N_EXTRA])
    out = np.empty(n)
    rear = _kinematics(y, p, REAR)
    front = _kinematics(y, p, FRONT)
    for j in range(n):
        b = extra_record(p, j)
        m = p.model
        P = _end_point(rear if m[b + EX_HALF_P] == 0.0 else front, m[b + EX_S_P])
        Q = _end_point(rear if m[b + EX_HALF_Q] == 0.0 else front, m[b + EX_S_Q])
        out[j] = np.hypot(Q[0] - P[0], Q[1] - P[1])
    return out


@njit(cache=True)
def extra_actuators(t, y, p):
    """The extra cables' tensions F_j [N] (free laws: max(F, 0) for a tension-only one), strokes
    u_j [m] and actuator powers P_j = -F_j du_j/dt [W] at (t, y): rows in that order, a column per
    extra cable."""
    n = int(p.model[P_N_EXTRA])
    out = np.empty((3, n))
    rear = _kinematics(y, p, REAR)
    front = _kinematics(y, p, FRONT)
    clock = extra_clock(t, y, p)
    for j in range(n):
        F, ux, uz, w, s, r, du = extra_cable(p, j, rear, front, clock)
        out[0, j] = F
        out[1, j] = extra_stroke(p, j, clock)[0]
        out[2, j] = -F * du
    return out

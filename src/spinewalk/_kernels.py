"""Compiled kernels of the combined rimless wheel with tensegrity spine (MODEL.md).

Everything here takes plain float arrays. The parameter vector ``p`` and the state vector ``y``
have the layouts below; ``spinewalk.params`` packs them from the validated models once.

State ``y`` (reduced coordinates: each half's stance foot is fixed and lives in ``p``)::

    [theta_r, gamma_r, theta_f, gamma_f, dtheta_r, dgamma_r, dtheta_f, dgamma_f, E_damp]

``E_damp`` is the energy dissipated by the cables so far (a quadrature carried along so that the
energy balance is a check of the integrator).
"""

import numpy as np
from numba import njit

from . import hybrid
from .hybrid import integrate_to_event

# ---- parameter vector layout -------------------------------------------------------------------
P_M, P_I, P_R, P_L, P_ML, P_LC, P_IL, P_G, P_PHI, P_K, P_C, P_A, P_ALPHA0, P_CABLE = range(14)
P_LN = 14  # 4 natural lengths, in cable order
P_FEET = 18  # x_r, z_r, x_f, z_f of the stance feet
P_LAST_STEP = 22  # time of each wheel's last forward step (rear, front), for the stall guard
P_STALL_TIME = 24  # seconds without a forward step that count as stalled
P_RATE_MAX = 25  # rad/s above which the state counts as runaway
P_SIZE = 26

CABLE_LINEAR = 0.0
CABLE_TENSION_ONLY = 1.0

NY = 9
REAR = 0
FRONT = 1

# Cables, in the paper's order S_a -> S_b -> S_c -> S_d -> S_a with S_a = T_f (MODEL.md):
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
# Switches of tension-only cables, watched either way and for those cables only: the force jumps
# (by c dD/dt) when a cable turns taut (G_SLACK: stretch D - l_n) and kinks where damping would
# make a taut cable push (G_CLIP: k (D - l_n) + c dD/dt). The integrator steps to each switch.
G_SLACK = 15  # 15..18
G_CLIP = 19  # 19..22
N_GUARDS = 23
GUARD_DIRECTION = np.array([1, 1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1,
                            0, 0, 0, 0, 0, 0, 0, 0])
# A cable switching again this soon after its last switch is chattering (sliding along D = l_n):
# its guard is then switched off until the next touchdown, and the step-size control takes over.
CHATTER_S = 1e-6

# ---- outcomes (the values of spinewalk.Outcome) ------------------------------------------------
WALKING, FELL, COLLAPSED, STALLED, LIFTED_OFF, DIVERGED = range(6)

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
EV_COLS = 33


@njit(cache=True)
def half_kinematics(y, p, half):
    """sin/cos of a half's angles, its hub position and hub velocity."""
    th = y[2 * half]
    ga = y[2 * half + 1]
    om = y[4 + 2 * half]
    R = p[P_R]
    st, ct = np.sin(th), np.cos(th)
    sg, cg = np.sin(ga), np.cos(ga)
    hx = p[P_FEET + 2 * half] + R * st
    hz = p[P_FEET + 2 * half + 1] + R * ct
    return st, ct, sg, cg, hx, hz, R * om * ct, -R * om * st


@njit(cache=True)
def point(y, p, half, s):
    """Position and velocity of the point at distance s along upper body ``half``."""
    st, ct, sg, cg, hx, hz, hvx, hvz = half_kinematics(y, p, half)
    nu = y[5 + 2 * half]
    return hx + s * sg, hz + s * cg, hvx + s * nu * cg, hvz - s * nu * sg


@njit(cache=True)
def cable_tension(stretch, Ddot, k, c, mode):
    """Paper Eq. 14: F = k (D - l_n) + c dD/dt; tension-only cables neither push nor damp when slack."""
    if mode == CABLE_TENSION_ONLY:
        if stretch <= 0.0:
            return 0.0
        return max(k * stretch + c * Ddot, 0.0)
    return k * stretch + c * Ddot


@njit(cache=True)
def elastic_energy(stretch, k, mode):
    if mode == CABLE_TENSION_ONLY and stretch <= 0.0:
        return 0.0
    return 0.5 * k * stretch * stretch


@njit(cache=True)
def cable(xp, zp, vxp, vzp, xq, zq, vxq, vzq, ln, k, c, mode):
    """One cable from P to Q (paper Eq. 11-15): (tension, ux, uz, dissipated power, stretch,
    dD/dt)."""
    dx = xq - xp
    dz = zq - zp
    D = np.sqrt(dx * dx + dz * dz)
    ux = dx / D
    uz = dz / D
    Ddot = (vxq - vxp) * ux + (vzq - vzp) * uz
    stretch = D - ln
    F = cable_tension(stretch, Ddot, k, c, mode)
    if mode == CABLE_TENSION_ONLY and stretch <= 0.0:
        power = 0.0
    else:
        power = (F - k * stretch) * Ddot  # c Ddot^2 for a linear cable
    return F, ux, uz, power, stretch, Ddot


@njit(cache=True)
def mechanics(y, p):
    """Stance dynamics (paper Eq. 1-15 in reduced coordinates, MODEL.md).

    Returns (acc, tension, force_r, force_f, power): the angular accelerations
    (ddtheta_r, ddgamma_r, ddtheta_f, ddgamma_f), the four cable tensions, the total cable force
    (Fx, Fz) on each half and the power dissipated in the cables.
    """
    acc, tension, force_r, force_f, power, stretch, rate = mechanics_full(y, p)
    return acc, tension, force_r, force_f, power


@njit(cache=True)
def mechanics_full(y, p):
    """:func:`mechanics`, plus each cable's stretch D - l_n and rate dD/dt."""
    k = p[P_K]
    c = p[P_C]
    mode = p[P_CABLE]
    R = p[P_R]
    L = p[P_L]
    a = p[P_A]
    str_, ctr, sgr, cgr, hxr, hzr, hvxr, hvzr = half_kinematics(y, p, REAR)
    stf, ctf, sgf, cgf, hxf, hzf, hvxf, hvzf = half_kinematics(y, p, FRONT)
    nur = y[5]
    nuf = y[7]
    # Cable points: A at s = a, T at s = L on each rod.
    Arx, Arz = hxr + a * sgr, hzr + a * cgr
    Arvx, Arvz = hvxr + a * nur * cgr, hvzr - a * nur * sgr
    Trx, Trz = hxr + L * sgr, hzr + L * cgr
    Trvx, Trvz = hvxr + L * nur * cgr, hvzr - L * nur * sgr
    Afx, Afz = hxf + a * sgf, hzf + a * cgf
    Afvx, Afvz = hvxf + a * nuf * cgf, hvzf - a * nuf * sgf
    Tfx, Tfz = hxf + L * sgf, hzf + L * cgf
    Tfvx, Tfvz = hvxf + L * nuf * cgf, hvzf - L * nuf * sgf
    F1, u1x, u1z, w1, s1, r1 = cable(Tfx, Tfz, Tfvx, Tfvz, Trx, Trz, Trvx, Trvz, p[P_LN], k, c, mode)
    F2, u2x, u2z, w2, s2, r2 = cable(Trx, Trz, Trvx, Trvz, Afx, Afz, Afvx, Afvz, p[P_LN + 1], k, c, mode)
    F3, u3x, u3z, w3, s3, r3 = cable(Afx, Afz, Afvx, Afvz, Arx, Arz, Arvx, Arvz, p[P_LN + 2], k, c, mode)
    F4, u4x, u4z, w4, s4, r4 = cable(Arx, Arz, Arvx, Arvz, Tfx, Tfz, Tfvx, Tfvz, p[P_LN + 3], k, c, mode)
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
    Qthr = R * (Frx * ctr - Frz * str_)
    Qgar = L * (fTrx * cgr - fTrz * sgr) + a * (fArx * cgr - fArz * sgr)
    Qthf = R * (Ffx * ctf - Ffz * stf)
    Qgaf = L * (fTfx * cgf - fTfz * sgf) + a * (fAfx * cgf - fAfz * sgf)

    m = p[P_M]
    ml = p[P_ML]
    lc = p[P_LC]
    g = p[P_G]
    Mt = m + ml
    M11 = Mt * R * R + p[P_I]
    M22 = ml * lc * lc + p[P_IL]
    ar_th, ar_ga = _half_acc(y[0], y[1], y[4], y[5], str_, sgr, Qthr, Qgar, M11, M22, ml * R * lc, Mt * g * R, ml * g * lc)
    af_th, af_ga = _half_acc(y[2], y[3], y[6], y[7], stf, sgf, Qthf, Qgaf, M11, M22, ml * R * lc, Mt * g * R, ml * g * lc)
    return ((ar_th, ar_ga, af_th, af_ga), (F1, F2, F3, F4), (Frx, Frz), (Ffx, Ffz),
            w1 + w2 + w3 + w4, (s1, s2, s3, s4), (r1, r2, r3, r4))


@njit(cache=True)
def _half_acc(th, ga, om, nu, st, sg, Qth, Qga, M11, M22, mRl, MgR, mgl):
    """Solve one half's 2x2 mass matrix for (ddtheta, ddgamma) (Lagrange's equations)."""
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
    slope normal (sin phi, cos phi), tangential along the downhill direction (cos phi, -sin phi).
    """
    R = p[P_R]
    lc = p[P_LC]
    Mt = p[P_M] + p[P_ML]
    ml = p[P_ML]
    th = y[2 * half]
    ga = y[2 * half + 1]
    om = y[4 + 2 * half]
    nu = y[5 + 2 * half]
    ath = acc[2 * half]
    aga = acc[2 * half + 1]
    ax = Mt * R * (ath * np.cos(th) - om * om * np.sin(th)) + ml * lc * (aga * np.cos(ga) - nu * nu * np.sin(ga))
    az = Mt * R * (-ath * np.sin(th) - om * om * np.cos(th)) + ml * lc * (-aga * np.sin(ga) - nu * nu * np.cos(ga))
    lx = ax - force[0]
    lz = az + Mt * p[P_G] - force[1]
    sp = np.sin(p[P_PHI])
    cp = np.cos(p[P_PHI])
    return lx * sp + lz * cp, lx * cp - lz * sp


@njit(cache=True)
def rhs(t, y, p, dydt):
    acc, tension, force_r, force_f, power = mechanics(y, p)
    dydt[0] = y[4]
    dydt[1] = y[5]
    dydt[2] = y[6]
    dydt[3] = y[7]
    dydt[4] = acc[0]
    dydt[5] = acc[1]
    dydt[6] = acc[2]
    dydt[7] = acc[3]
    dydt[8] = power


@njit(cache=True)
def cable_lengths(y, p):
    """Current lengths of the four cables, in cable order."""
    L = p[P_L]
    a = p[P_A]
    out = np.empty(4)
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
def energy(y, p):
    """(kinetic, gravitational, elastic) energy in J; heights are absolute (z up)."""
    m = p[P_M]
    ml = p[P_ML]
    R = p[P_R]
    lc = p[P_LC]
    g = p[P_G]
    Mt = m + ml
    M11 = Mt * R * R + p[P_I]
    M22 = ml * lc * lc + p[P_IL]
    kinetic = 0.0
    gravity = 0.0
    for h in range(2):
        th = y[2 * h]
        ga = y[2 * h + 1]
        om = y[4 + 2 * h]
        nu = y[5 + 2 * h]
        M12 = ml * R * lc * np.cos(th - ga)
        kinetic += 0.5 * M11 * om * om + M12 * om * nu + 0.5 * M22 * nu * nu
        z_hub = p[P_FEET + 2 * h + 1] + R * np.cos(th)
        gravity += g * (Mt * z_hub + ml * lc * np.cos(ga))
    elastic = 0.0
    D = cable_lengths(y, p)
    for j in range(4):
        elastic += elastic_energy(D[j] - p[P_LN + j], p[P_K], p[P_CABLE])
    return kinetic, gravity, elastic


@njit(cache=True)
def crossing(y, p):
    """Where the rods cross: (D, D * s_r, D * s_f) with D = sin(gamma_r - gamma_f).

    s_r, s_f are the distances from each hub to the intersection of the two rod lines; the
    products with D stay smooth when the rods turn parallel (D -> 0).
    """
    R = p[P_R]
    hrx = p[P_FEET + 0] + R * np.sin(y[0])
    hrz = p[P_FEET + 1] + R * np.cos(y[0])
    hfx = p[P_FEET + 2] + R * np.sin(y[2])
    hfz = p[P_FEET + 3] + R * np.cos(y[2])
    dx = hfx - hrx
    dz = hfz - hrz
    sr, cr = np.sin(y[1]), np.cos(y[1])
    sf, cf = np.sin(y[3]), np.cos(y[3])
    D = sr * cf - cr * sf
    return D, dx * cf - dz * sf, dx * cr - dz * sr


@njit(cache=True)
def guards(t, y, p, g):
    phi = p[P_PHI]
    alpha0 = p[P_ALPHA0]
    g[G_TOUCH_R] = y[0] - (phi + alpha0)
    g[G_TOUCH_F] = y[2] - (phi + alpha0)
    g[G_BACK_R] = y[0] - (phi - alpha0)
    g[G_BACK_F] = y[2] - (phi - alpha0)
    sp = np.sin(phi)
    cp = np.cos(phi)
    L = p[P_L]
    for h in range(2):
        x, z, vx, vz = point(y, p, h, L)
        g[G_FALL_R + h] = x * sp + z * cp
    D, Dsr, Dsf = crossing(y, p)
    a = p[P_A]
    g[G_COLLAPSE + 0] = Dsr - a * D
    g[G_COLLAPSE + 1] = L * D - Dsr
    g[G_COLLAPSE + 2] = Dsf - a * D
    g[G_COLLAPSE + 3] = L * D - Dsf
    acc, tension, force_r, force_f, power, stretch, rate = mechanics_full(y, p)
    g[G_LIFT_R] = ground_reaction(y, p, REAR, acc, force_r)[0]
    g[G_LIFT_F] = ground_reaction(y, p, FRONT, acc, force_f)[0]
    fastest = 0.0
    for j in range(4, 8):
        fastest = max(fastest, abs(y[j]))
    g[G_RUNAWAY] = p[P_RATE_MAX] - fastest
    g[G_STALL_R] = p[P_LAST_STEP + 0] + p[P_STALL_TIME] - t
    g[G_STALL_F] = p[P_LAST_STEP + 1] + p[P_STALL_TIME] - t
    for j in range(4):
        g[G_SLACK + j] = stretch[j]
        g[G_CLIP + j] = p[P_K] * stretch[j] + p[P_C] * rate[j]


@njit(cache=True)
def half_inertia(theta, gamma, p):
    """4x4 inertia matrix of one half in its coordinates (x, z, theta, gamma)."""
    m = p[P_M]
    ml = p[P_ML]
    R = p[P_R]
    lc = p[P_LC]
    Mt = m + ml
    ct, st = np.cos(theta), np.sin(theta)
    cg, sg = np.cos(gamma), np.sin(gamma)
    M = np.zeros((4, 4))
    M[0, 0] = Mt
    M[1, 1] = Mt
    M[0, 2] = M[2, 0] = Mt * R * ct
    M[1, 2] = M[2, 1] = -Mt * R * st
    M[0, 3] = M[3, 0] = ml * lc * cg
    M[1, 3] = M[3, 1] = -ml * lc * sg
    M[2, 2] = Mt * R * R + p[P_I]
    M[2, 3] = M[3, 2] = ml * R * lc * np.cos(theta - gamma)
    M[3, 3] = ml * lc * lc + p[P_IL]
    return M


@njit(cache=True)
def impact_map(theta, gamma, omega, nu, p, step):
    """Inelastic impact of one half's touching leg (paper Eq. 16-21 with MODEL.md's J_I).

    ``step`` is +1 for a forward touchdown (new leg at theta - 2 alpha0), -1 for a backward one.
    Returns (theta_new, omega_plus, nu_plus, dx_foot, dz_foot, qdot_plus, impulse) where the foot
    moves by (dx_foot, dz_foot), qdot_plus is the half's velocity in the old coordinates (its first
    two entries are the leaving foot's velocity) and impulse the ground's impulse on the new foot.
    """
    R = p[P_R]
    theta_n = theta - 2.0 * step * p[P_ALPHA0]
    M = half_inertia(theta, gamma, p)
    J = np.zeros((2, 4))
    J[0, 0] = 1.0
    J[1, 1] = 1.0
    J[0, 2] = R * (np.cos(theta) - np.cos(theta_n))
    J[1, 2] = -R * (np.sin(theta) - np.sin(theta_n))
    qd = np.zeros(4)
    qd[2] = omega
    qd[3] = nu
    MinvJT = np.linalg.solve(M, np.ascontiguousarray(J.T))
    X = J @ MinvJT
    impulse = -np.linalg.solve(X, J @ qd)  # Eq. 20
    qd_plus = qd + MinvJT @ impulse  # Eq. 21
    dx = R * (np.sin(theta) - np.sin(theta_n))
    dz = R * (np.cos(theta) - np.cos(theta_n))
    return theta_n, qd_plus[2], qd_plus[3], dx, dz, qd_plus, impulse


@njit(cache=True)
def impact_reset(y, p, half, step, record):
    """Apply the impact of ``half`` in place to (y, p) and fill the event ``record``."""
    record[EV_T] = np.nan
    record[EV_WHEEL] = half
    record[EV_DIR] = step
    for j in range(NY):
        record[EV_Y_BEFORE + j] = y[j]
    for j in range(4):
        record[EV_FEET_BEFORE + j] = p[P_FEET + j]
    ke0, vg0, ve0 = energy(y, p)
    theta_n, om, nu, dx, dz, qd_plus, impulse = impact_map(
        y[2 * half], y[2 * half + 1], y[4 + 2 * half], y[5 + 2 * half], p, step)
    y[2 * half] = theta_n
    y[4 + 2 * half] = om
    y[5 + 2 * half] = nu
    p[P_FEET + 2 * half] += dx
    p[P_FEET + 2 * half + 1] += dz
    ke1, vg1, ve1 = energy(y, p)
    for j in range(NY):
        record[EV_Y_AFTER + j] = y[j]
    for j in range(4):
        record[EV_FEET_AFTER + j] = p[P_FEET + j]
    sp = np.sin(p[P_PHI])
    cp = np.cos(p[P_PHI])
    record[EV_KE_LOSS] = ke0 - ke1
    record[EV_OLD_FOOT_VN] = qd_plus[0] * sp + qd_plus[1] * cp
    record[EV_IMPULSE_N] = impulse[0] * sp + impulse[1] * cp
    record[EV_IMPULSE_T] = impulse[0] * cp - impulse[1] * sp


@njit(cache=True)
def _violated(g):
    """Guards already on their far side: terminal ones at or below 0, normal forces below 0."""
    out = g <= 0.0
    out[G_LIFT_R] = g[G_LIFT_R] < 0.0
    out[G_LIFT_F] = g[G_LIFT_F] < 0.0
    return out


@njit(cache=True)
def judge(crossed, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off):
    """The run's fate from the guards in ``crossed``, in priority order: fall and collapse,
    runaway, lift-off (recorded once; terminal only on request), stall. Touchdowns are not here:
    they are resets. Returns (outcome, cause, lift_off_t, lift_off_wheel)."""
    for i in range(G_FALL_R, G_COLLAPSE + 4):
        if crossed[i] and outcome == WALKING:
            outcome = FELL if i < G_COLLAPSE else COLLAPSED
            cause = i
    if crossed[G_RUNAWAY] and outcome == WALKING:
        outcome = DIVERGED
        cause = G_RUNAWAY
    for h in range(2):
        if crossed[G_LIFT_R + h] and lift_off_wheel < 0:
            lift_off_t = t
            lift_off_wheel = h
            if stop_on_lift_off and outcome == WALKING:
                outcome = LIFTED_OFF
                cause = G_LIFT_R + h
    for h in range(2):
        if crossed[G_STALL_R + h] and outcome == WALKING:
            outcome = STALLED
            cause = G_STALL_R + h
    return outcome, cause, lift_off_t, lift_off_wheel


@njit(cache=True)
def simulate_kernel(p_in, y0, t0, t_end, rtol, atol, h_max, t_tol, simultaneous_s, out_times,
                    stop_on_lift_off, max_events, max_steps, stop_after_front_steps=0):
    """The hybrid run: integrate, and at each guard crossing apply the walker's reset or end the run.

    Returns (outcome, cause, t_final, y_final, p_final, events, n_events, out_y, out_feet, out_k,
    g_min, lift_off_t, lift_off_wheel, n_steps, n_rhs). ``cause`` is the index of the guard that
    ended the run (-1 when it reached t_end, -2 for a solver failure, -4 when it stopped after
    ``stop_after_front_steps`` > 0 front forward touchdowns, right after the last one's reset).
    """
    p = p_in.copy()
    y = y0.copy()
    p[P_LAST_STEP] = t0
    p[P_LAST_STEP + 1] = t0
    events = np.empty((max_events, EV_COLS))
    n_out = out_times.shape[0]
    out_y = np.empty((n_out, NY))
    out_feet = np.empty((n_out, 4))
    direction = GUARD_DIRECTION.copy()
    active = np.ones(N_GUARDS, dtype=np.bool_)
    tension_only = p[P_CABLE] == CABLE_TENSION_ONLY
    for j in range(G_SLACK, N_GUARDS):
        active[j] = tension_only
    last_switch = np.full(N_GUARDS, -np.inf)
    fired = np.zeros(N_GUARDS, dtype=np.bool_)
    g_min = np.full(N_GUARDS, np.inf)
    g = np.empty(N_GUARDS)
    lift_off_t = np.nan
    lift_off_wheel = -1
    n_events = 0
    out_k = 0
    n_steps = 0
    n_rhs = 0
    t = t0
    h = 0.0
    outcome = WALKING
    cause = -1
    n_front_steps = 0

    # A start that already breaks a terminal condition ends at once.
    guards(t, y, p, g)
    for i in range(N_GUARDS):
        g_min[i] = g[i]
    outcome, cause, lift_off_t, lift_off_wheel = judge(
        _violated(g), t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
    if outcome != WALKING:
        return (outcome, cause, t, y, p, events, n_events, out_y, out_feet, out_k, g_min,
                lift_off_t, lift_off_wheel, n_steps, n_rhs)

    while True:
        k_before = out_k
        if lift_off_wheel >= 0:  # only the first lift-off is reported
            active[G_LIFT_R] = False
            active[G_LIFT_F] = False
        code, t, h, out_k, ns, nr = integrate_to_event(
            rhs, guards, direction, active, t, y, t_end, h, p, rtol, atol, h_max, t_tol,
            simultaneous_s, out_times, out_y, out_k, g_min, fired, max_steps - n_steps)
        n_steps += ns
        n_rhs += nr
        for k in range(k_before, out_k):
            for j in range(4):
                out_feet[k, j] = p[P_FEET + j]
        if code == hybrid.REACHED_END:
            break
        finite = True
        for j in range(NY):
            if not np.isfinite(y[j]):
                finite = False
        if code != hybrid.EVENT or not finite:
            outcome = DIVERGED
            cause = -2
            break
        # Terminal guards first: a fall or collapse ends the run before any reset.
        outcome, cause, lift_off_t, lift_off_wheel = judge(
            fired, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
        if outcome != WALKING:
            break
        for j in range(G_SLACK, N_GUARDS):
            if fired[j]:
                if t - last_switch[j] < CHATTER_S:
                    active[j] = False
                last_switch[j] = t
        # Touchdowns: each wheel takes its own impulse; simultaneous ones both happen.
        reset = False
        for h_ in range(2):
            for step in (1, -1):
                gi = (G_TOUCH_R if step == 1 else G_BACK_R) + h_
                if not fired[gi]:
                    continue
                if n_events >= max_events:
                    outcome = DIVERGED
                    cause = -3
                    break
                impact_reset(y, p, h_, step, events[n_events])
                for j in range(G_SLACK, N_GUARDS):
                    active[j] = tension_only
                events[n_events, EV_T] = t
                n_events += 1
                reset = True
                if step == 1:
                    p[P_LAST_STEP + h_] = t
                    if h_ == FRONT:
                        n_front_steps += 1
                    # The new stance leg sits on its backward-touchdown line: rolling back at
                    # once is a backward touchdown now (the guard cannot see a crossing from 0).
                    if y[4 + 2 * h_] <= 0.0 and outcome == WALKING:
                        outcome = STALLED
                        cause = G_BACK_R + h_
                elif outcome == WALKING:
                    outcome = STALLED
                    cause = gi
        if outcome != WALKING:
            break
        if reset:
            # A new stance can start with a negative normal force: no crossing to locate then.
            guards(t, y, p, g)
            g_min[G_LIFT_R] = min(g_min[G_LIFT_R], g[G_LIFT_R])
            g_min[G_LIFT_F] = min(g_min[G_LIFT_F], g[G_LIFT_F])
            lifted = np.zeros(N_GUARDS, dtype=np.bool_)
            lifted[G_LIFT_R] = g[G_LIFT_R] < 0.0
            lifted[G_LIFT_F] = g[G_LIFT_F] < 0.0
            outcome, cause, lift_off_t, lift_off_wheel = judge(
                lifted, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
            if outcome != WALKING:
                break
        if stop_after_front_steps > 0 and n_front_steps >= stop_after_front_steps:
            cause = -4
            break
    return (outcome, cause, t, y, p, events, n_events, out_y, out_feet, out_k, g_min,
            lift_off_t, lift_off_wheel, n_steps, n_rhs)


@njit(cache=True)
def observe(ys, feet, p_in):
    """Observables at each sample: tensions (4), normal (2), tangential (2), hubs (4), energies (3)."""
    n = ys.shape[0]
    out = np.empty((n, 15))
    p = p_in.copy()
    for i in range(n):
        y = ys[i]
        for j in range(4):
            p[P_FEET + j] = feet[i, j]
        acc, tension, force_r, force_f, power = mechanics(y, p)
        for j in range(4):
            out[i, j] = tension[j]
        for h in range(2):
            normal, tangential = ground_reaction(y, p, h, acc, force_r if h == 0 else force_f)
            out[i, 4 + h] = normal
            out[i, 6 + h] = tangential
            out[i, 8 + 2 * h] = p[P_FEET + 2 * h] + p[P_R] * np.sin(y[2 * h])
            out[i, 9 + 2 * h] = p[P_FEET + 2 * h + 1] + p[P_R] * np.cos(y[2 * h])
        kinetic, gravity, elastic = energy(y, p)
        out[i, 12] = kinetic
        out[i, 13] = gravity
        out[i, 14] = elastic
    return out

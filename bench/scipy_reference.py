"""Independent reference simulation of the combined rimless wheel with tensegrity spine.

Plain numpy + scipy, written from the model specification alone (docs/model.md states it), with no
code shared with the fast implementation. It serves as the speed baseline and as a cross-check of the
numbers of the fast implementation.

Model in brief (see docs/model.md):
  * two halves i in {r, f}; each is a rimless wheel (N massless legs of length R, hub
    mass m, hub inertia I) with a rod hinged at the hub (mass m_l, COM at l_c, inertia
    I_l about its COM, length L);
  * q = [x_r, z_r, theta_r, gamma_r, x_f, z_f, theta_f, gamma_f]; in stance the feet
    (x_i, z_i) are fixed, so only the four angles are integrated;
  * four linear spring-damper cables T_f-T_r, T_r-A_f, A_f-A_r, A_r-T_f
    (A at s = a, T at s = L along each rod), F = k (D - l_n) + c dD/dt, tension positive;
  * forward touchdown of wheel i at theta_i = phi + alpha0: inelastic impact of half i
    only, then the coordinates are re-based on the new foot.

Equations of motion (derived here with Lagrange, foot of half i fixed):
  hub      h = foot + R (sin th, cos th)
  rod COM  c = h + l_c (sin ga, cos ga)
  T_i = 1/2 [(m + m_l) R^2 + I] thd^2 + m_l R l_c cos(th - ga) thd gad
        + 1/2 [m_l l_c^2 + I_l] gad^2
  V_i = g [(m + m_l) (z_foot + R cos th) + m_l l_c cos ga]
  =>  [M11 M12; M12 M22] [thdd; gadd] =
        [ g (m+m_l) R sin th - m_l R l_c sin(th-ga) gad^2 + Q_th ;
          g m_l l_c sin ga   + m_l R l_c sin(th-ga) thd^2 + Q_ga ]
  with M11 = (m+m_l) R^2 + I, M12 = m_l R l_c cos(th-ga), M22 = m_l l_c^2 + I_l and
  Q = sum over cable end points on half i of J_point^T f_point (generalized cable forces).
  The halves are coupled only through the cable forces (block-diagonal inertia).

Usage:
    python bench/scipy_reference.py            # default run, prints the result and wall time
    python bench/scipy_reference.py --check    # physics checks (rimless wheel, energy)
"""

import sys
import time

import numpy as np
from scipy.integrate import quad, solve_ivp

DEFAULTS = dict(
    m=0.5,        # hub mass [kg]
    I=0.0625,     # hub inertia [kg m^2]
    R=0.5,        # leg length [m]
    L=1.5,        # rod length [m]
    g=9.81,       # gravity [m/s^2]
    phi=0.1,      # slope [rad]
    k=500.0,      # cable stiffness [N/m]
    c=5.0,        # cable damping [N s/m]
    N=8,          # legs per wheel
    m_l=0.5,      # rod mass [kg]
    l_c=None,     # rod COM distance from hub [m]; default L/2
    I_l=None,     # rod inertia about its COM [kg m^2]; default m_l L^2 / 12
    a=0.0,        # lower cable point A along the rod [m]
)

STALL_TIME = 5.0  # a wheel with no forward step for this long -> 'stalled'

REAR, FRONT = 0, 1

EVENT_NAMES = ['fwd_r', 'fwd_f', 'bwd_r', 'bwd_f', 'fall_r', 'fall_f',
               'collapse_r_lo', 'collapse_r_hi', 'collapse_f_lo', 'collapse_f_hi']


# ----------------------------------------------------------------------------------
# parameters and geometry
# ----------------------------------------------------------------------------------

def make_params(**overrides):
    unknown = set(overrides) - set(DEFAULTS)
    if unknown:
        raise TypeError('unknown parameter(s): %s' % ', '.join(sorted(unknown)))
    p = dict(DEFAULTS)
    p.update(overrides)
    if p['l_c'] is None:
        p['l_c'] = p['L'] / 2.0
    if p['I_l'] is None:
        p['I_l'] = p['m_l'] * p['L'] ** 2 / 12.0
    p['N'] = int(p['N'])
    p['alpha0'] = np.pi / p['N']
    # a rod without any inertia has no dynamics of its own; allowed only without cables
    p['rod_massless'] = (p['m_l'] == 0.0 and p['I_l'] == 0.0)
    if p['rod_massless'] and (p['k'] != 0.0 or p['c'] != 0.0):
        raise ValueError('a massless rod (m_l = I_l = 0) needs k = c = 0')
    return p


def rest_lengths(p, alpha, d):
    """Natural cable lengths = lengths in the rest shape (docs/model.md)."""
    L, a = p['L'], p['a']
    top = 2.0 * (L - d) * np.sin(alpha / 2.0)
    side = np.sqrt((L - d) ** 2 + (d - a) ** 2 + 2.0 * (L - d) * (d - a) * np.cos(alpha))
    bottom = 2.0 * (d - a) * np.sin(alpha / 2.0)
    return top, side, bottom


def make_cables(p, alpha, d):
    """Cables as (half_1, s_1, half_2, s_2, natural length)."""
    top, side, bottom = rest_lengths(p, alpha, d)
    L, a = p['L'], p['a']
    return [
        (FRONT, L, REAR, L, top),      # 1. T_f - T_r
        (REAR, L, FRONT, a, side),     # 2. T_r - A_f
        (FRONT, a, REAR, a, bottom),   # 3. A_f - A_r
        (REAR, a, FRONT, L, side),     # 4. A_r - T_f
    ]


def unpack(y):
    """state y = [th_r, ga_r, th_f, ga_f, thd_r, gad_r, thd_f, gad_f, E_damp]"""
    th = (y[0], y[2])
    ga = (y[1], y[3])
    thd = (y[4], y[6])
    gad = (y[5], y[7])
    return th, ga, thd, gad


def hub_position(foot, th, R):
    return np.array([foot[0] + R * np.sin(th), foot[1] + R * np.cos(th)])


def rod_point(foot, th, ga, s, R):
    return np.array([foot[0] + R * np.sin(th) + s * np.sin(ga),
                     foot[1] + R * np.cos(th) + s * np.cos(ga)])


def rod_point_jacobian(th, ga, s, R):
    """d(point)/d(th, ga) with the foot fixed."""
    return np.array([[R * np.cos(th), s * np.cos(ga)],
                     [-R * np.sin(th), -s * np.sin(ga)]])


def cross2(u, v):
    return u[0] * v[1] - u[1] * v[0]


# ----------------------------------------------------------------------------------
# dynamics
# ----------------------------------------------------------------------------------

def cable_forces(y, feet, p, cables):
    """Generalized cable forces Q[i] = (Q_th, Q_ga) of each half and damping power."""
    th, ga, thd, gad = unpack(y)
    R, k, c = p['R'], p['k'], p['c']
    Q = np.zeros((2, 2))
    power = 0.0
    for (i, si, j, sj, ln) in cables:
        Pi = rod_point(feet[i], th[i], ga[i], si, R)
        Pj = rod_point(feet[j], th[j], ga[j], sj, R)
        Ji = rod_point_jacobian(th[i], ga[i], si, R)
        Jj = rod_point_jacobian(th[j], ga[j], sj, R)
        Vi = Ji @ np.array([thd[i], gad[i]])
        Vj = Jj @ np.array([thd[j], gad[j]])
        dvec = Pj - Pi
        D = np.sqrt(dvec @ dvec)
        dhat = dvec / D
        Ddot = (Vj - Vi) @ dhat
        F = k * (D - ln) + c * Ddot          # tension positive, pulls the ends together
        Q[i] += Ji.T @ (F * dhat)            # force on end i points toward end j
        Q[j] += Jj.T @ (-F * dhat)
        power += c * Ddot ** 2
    return Q, power


def rhs(t, y, feet, p, cables):
    th, ga, thd, gad = unpack(y)
    m, I, R, g = p['m'], p['I'], p['R'], p['g']
    m_l, l_c, I_l = p['m_l'], p['l_c'], p['I_l']

    Q, power = cable_forces(y, feet, p, cables)

    dy = np.zeros(9)
    dy[0], dy[1], dy[2], dy[3] = thd[0], gad[0], thd[1], gad[1]
    for i in (REAR, FRONT):
        s = np.sin(th[i] - ga[i])
        M11 = (m + m_l) * R ** 2 + I
        b_th = g * (m + m_l) * R * np.sin(th[i]) - m_l * R * l_c * s * gad[i] ** 2 + Q[i, 0]
        if p['rod_massless']:
            acc = np.array([b_th / M11, 0.0])
        else:
            M12 = m_l * R * l_c * np.cos(th[i] - ga[i])
            M22 = m_l * l_c ** 2 + I_l
            b_ga = g * m_l * l_c * np.sin(ga[i]) + m_l * R * l_c * s * thd[i] ** 2 + Q[i, 1]
            acc = np.linalg.solve(np.array([[M11, M12], [M12, M22]]), np.array([b_th, b_ga]))
        dy[4 + 2 * i] = acc[0]
        dy[5 + 2 * i] = acc[1]
    dy[8] = power
    return dy


def half_mass_matrix(th, ga, p):
    """4x4 inertia matrix of one half in (x, z, theta, gamma)."""
    m, I, R = p['m'], p['I'], p['R']
    m_l, l_c, I_l = p['m_l'], p['l_c'], p['I_l']
    Jh = np.array([[1.0, 0.0, R * np.cos(th), 0.0],
                   [0.0, 1.0, -R * np.sin(th), 0.0]])
    Jc = np.array([[1.0, 0.0, R * np.cos(th), l_c * np.cos(ga)],
                   [0.0, 1.0, -R * np.sin(th), -l_c * np.sin(ga)]])
    return m * Jh.T @ Jh + m_l * Jc.T @ Jc + np.diag([0.0, 0.0, I, I_l])


def energy(y, feet, p, cables):
    """Total mechanical energy (kinetic + gravity with absolute heights + cables)."""
    th, ga, thd, gad = unpack(y)
    R, g, m, m_l, l_c = p['R'], p['g'], p['m'], p['m_l'], p['l_c']
    E = 0.0
    for i in (REAR, FRONT):
        M = half_mass_matrix(th[i], ga[i], p)
        qd = np.array([0.0, 0.0, thd[i], gad[i]])
        E += 0.5 * qd @ M @ qd
        z_hub = feet[i][1] + R * np.cos(th[i])
        z_com = z_hub + l_c * np.cos(ga[i])
        E += g * (m * z_hub + m_l * z_com)
    for (i, si, j, sj, ln) in cables:
        Pi = rod_point(feet[i], th[i], ga[i], si, R)
        Pj = rod_point(feet[j], th[j], ga[j], sj, R)
        D = np.linalg.norm(Pj - Pi)
        E += 0.5 * p['k'] * (D - ln) ** 2
    return E


def slope_position_of_hub_midpoint(y, feet, p):
    th, ga, thd, gad = unpack(y)
    mid = 0.5 * (hub_position(feet[0], th[0], p['R']) + hub_position(feet[1], th[1], p['R']))
    return mid[0] * np.cos(p['phi']) - mid[1] * np.sin(p['phi'])


def impact(i, y, feet, p):
    """Forward touchdown of wheel i: inelastic impact of half i, re-base on the new foot.

    Returns the new state, the new foot, the kinetic energy lost and the normal velocity
    of the old foot just after the impact (> 0: it leaves the ground)."""
    th, ga, thd, gad = unpack(y)
    R, phi = p['R'], p['phi']
    th_i, ga_i = th[i], ga[i]
    th_n = th_i - 2.0 * p['alpha0']
    M = half_mass_matrix(th_i, ga_i, p)
    JI = np.array([[1.0, 0.0, R * (np.cos(th_i) - np.cos(th_n)), 0.0],
                   [0.0, 1.0, -R * (np.sin(th_i) - np.sin(th_n)), 0.0]])
    qd_minus = np.array([0.0, 0.0, thd[i], gad[i]])
    if p['rod_massless']:
        idx = [0, 1, 2]          # gamma carries no inertia: keep its rate, impact on (x, z, theta)
    else:
        idx = [0, 1, 2, 3]
    Ms = M[np.ix_(idx, idx)]
    Js = JI[:, idx]
    Minv_JT = np.linalg.solve(Ms, Js.T)
    X = Js @ Minv_JT
    qd_plus = qd_minus.copy()
    qd_plus[idx] = qd_minus[idx] - Minv_JT @ np.linalg.solve(X, Js @ qd_minus[idx])
    ke_loss = 0.5 * qd_minus @ M @ qd_minus - 0.5 * qd_plus @ M @ qd_plus
    old_foot_vn = qd_plus[0] * np.sin(phi) + qd_plus[1] * np.cos(phi)

    new_foot = (feet[i][0] + R * (np.sin(th_i) - np.sin(th_n)),
                feet[i][1] + R * (np.cos(th_i) - np.cos(th_n)))
    y_new = np.array(y, dtype=float)
    y_new[2 * i] = th_n
    y_new[4 + 2 * i] = qd_plus[2]
    y_new[5 + 2 * i] = qd_plus[3]
    return y_new, new_foot, ke_loss, old_foot_vn


# ----------------------------------------------------------------------------------
# events (value crossing zero; all terminal)
# ----------------------------------------------------------------------------------

def make_events(p):
    phi, alpha0, R, L, a = p['phi'], p['alpha0'], p['R'], p['L'], p['a']

    def fwd_r(t, y, feet, p_, cab):
        return y[0] - (phi + alpha0)

    def fwd_f(t, y, feet, p_, cab):
        return y[2] - (phi + alpha0)

    def bwd_r(t, y, feet, p_, cab):
        return y[0] - (phi - alpha0)

    def bwd_f(t, y, feet, p_, cab):
        return y[2] - (phi - alpha0)

    def top_height(i, y, feet):
        T = rod_point(feet[i], y[2 * i], y[2 * i + 1], L, R)
        return T[0] * np.sin(phi) + T[1] * np.cos(phi)

    def fall_r(t, y, feet, p_, cab):
        return top_height(REAR, y, feet)

    def fall_f(t, y, feet, p_, cab):
        return top_height(FRONT, y, feet)

    def crossing(y, feet):
        """D = cross(u_r, u_f), D*s_r = cross(Delta, u_f), D*s_f = cross(Delta, u_r)."""
        hr = hub_position(feet[REAR], y[0], R)
        hf = hub_position(feet[FRONT], y[2], R)
        ur = np.array([np.sin(y[1]), np.cos(y[1])])
        uf = np.array([np.sin(y[3]), np.cos(y[3])])
        delta = hf - hr
        D = cross2(ur, uf)
        return D, cross2(delta, uf), cross2(delta, ur)

    def collapse_r_lo(t, y, feet, p_, cab):
        D, Dsr, Dsf = crossing(y, feet)
        return Dsr - a * D                  # D (s_r - a)

    def collapse_r_hi(t, y, feet, p_, cab):
        D, Dsr, Dsf = crossing(y, feet)
        return L * D - Dsr                  # D (L - s_r)

    def collapse_f_lo(t, y, feet, p_, cab):
        D, Dsr, Dsf = crossing(y, feet)
        return Dsf - a * D                  # D (s_f - a)

    def collapse_f_hi(t, y, feet, p_, cab):
        D, Dsr, Dsf = crossing(y, feet)
        return L * D - Dsf                  # D (L - s_f)

    events = [fwd_r, fwd_f, bwd_r, bwd_f, fall_r, fall_f,
              collapse_r_lo, collapse_r_hi, collapse_f_lo, collapse_f_hi]
    directions = [1, 1, -1, -1, -1, -1, -1, -1, -1, -1]
    for ev, dr in zip(events, directions):
        ev.terminal = True
        ev.direction = dr
    return events


# ----------------------------------------------------------------------------------
# simulation
# ----------------------------------------------------------------------------------

def initial_state(p, alpha, kappa):
    """Paper Eq. 22: rest shape of the spine, both wheels rolling at 2 rad/s."""
    phi = p['phi']
    d = kappa * p['L']
    feet = [(0.0, 0.0),
            (2.0 * d * np.cos(phi) * np.sin(alpha / 2.0),
             -2.0 * d * np.sin(phi) * np.sin(alpha / 2.0))]
    y0 = np.array([0.0, phi + alpha / 2.0, 0.0, phi - alpha / 2.0,
                   2.0, 0.0, 2.0, 0.0, 0.0])
    return y0, feet, d


def _simulate(alpha_deg=150.0, kappa=0.8, t_end=40.0, rtol=1e-10, atol=1e-10,
              y0=None, feet0=None, **params):
    """Full simulation; returns the public result plus internal records."""
    p = make_params(**params)
    alpha = np.deg2rad(alpha_deg)
    y_init, feet_init, d = initial_state(p, alpha, kappa)
    if y0 is not None:
        y_init = np.array(y0, dtype=float)
    if feet0 is not None:
        feet_init = [tuple(f) for f in feet0]
    cables = make_cables(p, alpha, d)
    events = make_events(p)

    t = 0.0
    y = y_init.copy()
    feet = [tuple(f) for f in feet_init]
    E0 = energy(y, feet, p, cables)
    impact_loss = 0.0
    n_rhs = 0
    front_impacts, rear_impacts = [], []
    front_s = []                 # slope position of the hub midpoint at front impacts
    impacts = []                 # (t, wheel, thd-, thd+, KE lost, old-foot normal velocity)
    last_fwd = [0.0, 0.0]
    outcome = None
    message = ''

    while outcome is None:
        deadline = min(last_fwd) + STALL_TIME
        t_stop = min(t_end, deadline)
        sol = solve_ivp(rhs, (t, t_stop), y, method='DOP853', rtol=rtol, atol=atol,
                        events=events, args=(feet, p, cables))
        n_rhs += sol.nfev
        if sol.status == -1:
            outcome, message = 'diverged', sol.message
            if sol.t.size and np.all(np.isfinite(sol.y[:, -1])):
                t, y = sol.t[-1], sol.y[:, -1]
            break
        if not np.all(np.isfinite(sol.y[:, -1])):
            outcome, message = 'diverged', 'non-finite state'
            break
        t, y = sol.t[-1], sol.y[:, -1].copy()

        if sol.status == 0:                        # reached t_stop without event
            if t_stop >= t_end:
                outcome = 'walking'
            else:
                outcome, message = 'stalled', 'no forward step for %g s' % STALL_TIME
            break

        fired = [n for n in range(len(events)) if len(sol.t_events[n]) > 0]
        name = EVENT_NAMES[fired[0]]
        y = sol.y_events[fired[0]][-1].copy()
        t = sol.t_events[fired[0]][-1]
        if name.startswith('fall'):
            outcome, message = 'fell', name
            break
        if name.startswith('collapse'):
            outcome, message = 'collapsed', name
            break
        if name.startswith('bwd'):
            outcome, message = 'stalled', 'backward touchdown (%s)' % name
            break

        # forward touchdown: this wheel, plus the other one if it touches at the same instant
        touching = []
        for i in (REAR, FRONT):
            gap = y[2 * i] - (p['phi'] + p['alpha0'])
            if EVENT_NAMES[fired[0]] == ('fwd_r', 'fwd_f')[i] or (abs(gap) < 1e-12 and y[4 + 2 * i] > 0):
                touching.append(i)
        if FRONT in touching:   # hubs are continuous through the impact: record before reset
            front_impacts.append(t)
            front_s.append(slope_position_of_hub_midpoint(y, feet, p))
        for i in touching:
            thd_minus = y[4 + 2 * i]
            y, new_foot, ke_loss, vn = impact(i, y, feet, p)
            feet = list(feet)
            feet[i] = new_foot
            impact_loss += ke_loss
            impacts.append((t, i, thd_minus, y[4 + 2 * i], ke_loss, vn))
            last_fwd[i] = t
            if i == REAR:
                rear_impacts.append(t)
        for i in touching:
            if y[4 + 2 * i] <= 0.0:   # rolls straight back onto the old leg
                outcome, message = 'stalled', 'wheel %s rolls back after impact' % 'rf'[i]
        if outcome is not None:
            break
        if t >= t_end:
            outcome = 'walking'

    E_final = energy(y, feet, p, cables)
    damping_loss = y[8]
    residual = E_final - E0 + impact_loss + damping_loss

    speed = step_period = float('nan')
    if outcome == 'walking' and len(front_impacts) >= 11:
        tA, tB = front_impacts[-11], front_impacts[-1]
        speed = (front_s[-1] - front_s[-11]) / (tB - tA)
        step_period = (tB - tA) / 10.0

    result = {
        'outcome': outcome,
        't_final': float(t),
        'speed': float(speed),
        'step_period': float(step_period),
        'front_impacts': [float(v) for v in front_impacts],
        'rear_impacts': [float(v) for v in rear_impacts],
        'energy_residual': float(residual),
        'E0': float(E0),
        'n_rhs': int(n_rhs),
    }
    internal = dict(p=p, y=y, feet=feet, E_final=E_final, impact_loss=impact_loss,
                    damping_loss=damping_loss, impacts=impacts, message=message,
                    cables=cables)
    return result, internal


def simulate_scipy(alpha_deg=150.0, kappa=0.8, t_end=40.0, rtol=1e-10, atol=1e-10, **params):
    """Simulate one run (docs/model.md) with scipy's DOP853 and event location.

    params override the defaults by name: m, I, R, L, m_l, l_c, I_l, N, a, g, phi, k, c.
    Returns a dict with outcome, t_final, speed, step_period, front_impacts, rear_impacts,
    energy_residual (E(t_final) - E(0) + impact and damping losses), E0 and n_rhs."""
    result, _ = _simulate(alpha_deg=alpha_deg, kappa=kappa, t_end=t_end,
                          rtol=rtol, atol=atol, **params)
    return result


# ----------------------------------------------------------------------------------
# physics checks
# ----------------------------------------------------------------------------------

def physics_checks():
    ok_all = True

    # (1) plain rimless wheels: no rod, no cables -> closed-form fixed point
    res, info = _simulate(t_end=30.0, m_l=0.0, I_l=0.0, k=0.0, c=0.0)
    p = info['p']
    m, I, R, g, phi, a0 = p['m'], p['I'], p['R'], p['g'], p['phi'], p['alpha0']
    Iw = m * R ** 2 + I
    eps = (m * R ** 2 * np.cos(2 * a0) + I) / Iw
    dE = 2 * m * g * R * np.sin(a0) * np.sin(phi)
    ke_pre = dE / (1 - eps ** 2)
    ke_post = eps ** 2 * ke_pre
    thd_pre = np.sqrt(2 * ke_pre / Iw)
    thd_post = np.sqrt(2 * ke_post / Iw)
    print('(1) rimless wheels: outcome %s, %d front / %d rear impacts'
          % (res['outcome'], len(res['front_impacts']), len(res['rear_impacts'])))
    for i in (REAR, FRONT):
        last = [imp for imp in info['impacts'] if imp[1] == i][-1]
        ke_m = 0.5 * Iw * last[2] ** 2
        ke_p = 0.5 * Iw * last[3] ** 2
        print('    wheel %s: thd- %.12f (closed form %.12f), thd+ %.12f (closed form %.12f)'
              % ('rf'[i], last[2], thd_pre, last[3], thd_post))
        print('             KE- rel err %.2e, KE+ rel err %.2e, impact ratio thd+/thd- = %.12f'
              ' (eps %.12f)' % (ke_m / ke_pre - 1, ke_p / ke_post - 1, last[3] / last[2], eps))
        ok = abs(ke_m / ke_pre - 1) < 1e-8 and abs(ke_p / ke_post - 1) < 1e-8
        ok_all &= ok
    # step period from the stance integral, speed = step length / period
    Tstep = quad(lambda th: 1.0 / np.sqrt(thd_post ** 2 + 2 * m * g * R
                                          * (np.cos(phi - a0) - np.cos(th)) / Iw),
                 phi - a0, phi + a0, epsabs=1e-14, epsrel=1e-14)[0]
    step = 2 * R * np.sin(a0)
    print('    step period %.12f (stance integral %.12f), speed %.12f (closed form %.12f)'
          % (res['step_period'], Tstep, res['speed'], step / Tstep))
    print('    energy residual %.3e (E0 %.6f)' % (res['energy_residual'], res['E0']))
    ok_all &= abs(res['energy_residual']) < 1e-8
    ok_all &= abs(res['step_period'] / Tstep - 1) < 1e-8 and abs(res['speed'] * Tstep / step - 1) < 1e-8

    # (2) c = 0, short run with no impact: energy conserved
    res, info = _simulate(t_end=0.15, c=0.0)
    n_imp = len(res['front_impacts']) + len(res['rear_impacts'])
    drift = info['E_final'] - res['E0']
    print('(2) c = 0, t_end 0.15 s: outcome %s, impacts %d, E(t)-E(0) = %.3e, relative %.3e'
          % (res['outcome'], n_imp, drift, drift / abs(res['E0'])))
    ok_all &= (n_imp == 0 and abs(drift / res['E0']) < 1e-8)

    # (2b) c = 0, with impacts: E(t)-E(0)+impact losses
    res, info = _simulate(t_end=5.0, c=0.0)
    print('(2b) c = 0, t_end 5 s: outcome %s, impacts %d/%d, residual %.3e'
          % (res['outcome'], len(res['front_impacts']), len(res['rear_impacts']),
             res['energy_residual']))

    # (4) equations of motion against the 8-coordinate Euler-Lagrange equations, built by
    #     finite differences of T = 1/2 qd^T M(q) qd and V(q) (c = 0: conservative cables)
    p = make_params(c=0.0)
    alpha = np.deg2rad(150.0)
    y0, feet0, d = initial_state(p, alpha, 0.8)
    cables = make_cables(p, alpha, d)
    Dinit = [np.linalg.norm(rod_point(feet0[j], y0[2 * j], y0[2 * j + 1], sj, p['R'])
                            - rod_point(feet0[i], y0[2 * i], y0[2 * i + 1], si, p['R'])) - ln
             for (i, si, j, sj, ln) in cables]
    print('(4) initial cable stretch D - l_n: %s' % np.array2string(np.array(Dinit), precision=2))
    ok_all &= max(abs(v) for v in Dinit) < 1e-12

    def full_M(q):
        M = np.zeros((8, 8))
        M[0:4, 0:4] = half_mass_matrix(q[2], q[3], p)
        M[4:8, 4:8] = half_mass_matrix(q[6], q[7], p)
        return M

    def full_V(q):
        feet = [(q[0], q[1]), (q[4], q[5])]
        y = np.array([q[2], q[3], q[6], q[7], 0, 0, 0, 0, 0.0])
        return energy(y, feet, p, cables)   # zero rates: potential only

    rng = np.random.default_rng(1)
    worst = 0.0
    for _trial in range(5):
        y = y0.copy()
        y[:4] += rng.normal(scale=0.2, size=4)
        y[4:8] = rng.normal(scale=2.0, size=4)
        feet = [feet0[0], (feet0[1][0] + 0.1 * rng.normal(), feet0[1][1] + 0.1 * rng.normal())]
        q = np.array([feet[0][0], feet[0][1], y[0], y[1], feet[1][0], feet[1][1], y[2], y[3]])
        qd = np.array([0, 0, y[4], y[5], 0, 0, y[6], y[7]])
        h = 1e-6
        dM = []
        dT = np.zeros(8)
        dV = np.zeros(8)
        for j in range(8):
            e = np.zeros(8)
            e[j] = h
            Mp, Mm = full_M(q + e), full_M(q - e)
            dM.append((Mp - Mm) / (2 * h))
            dT[j] = 0.5 * qd @ ((Mp - Mm) / (2 * h)) @ qd
            dV[j] = (full_V(q + e) - full_V(q - e)) / (2 * h)
        Mdot = sum(dM[j] * qd[j] for j in range(8))
        rest = Mdot @ qd - dT + dV                 # M qdd + rest = Jc^T lambda
        ang = [2, 3, 6, 7]
        qdd_ang = np.linalg.solve(full_M(q)[np.ix_(ang, ang)], -rest[ang])
        dy = rhs(0.0, y, feet, p, cables)
        err = np.max(np.abs(qdd_ang - dy[[4, 5, 6, 7]])) / np.max(np.abs(qdd_ang))
        worst = max(worst, err)
    print('    reduced EOM vs finite-difference Euler-Lagrange: max rel diff %.2e' % worst)
    ok_all &= worst < 1e-6

    # (3) default run
    t0 = time.perf_counter()
    res, info = _simulate()
    wall = time.perf_counter() - t0
    print('(3) default: outcome %s, t_final %.6f, residual %.3e (E0 %.6f, impact loss %.6f,'
          ' damping loss %.6f), wall %.2f s'
          % (res['outcome'], res['t_final'], res['energy_residual'], res['E0'],
             info['impact_loss'], info['damping_loss'], wall))
    vns = [imp[5] for imp in info['impacts']]
    print('    min normal velocity of the old foot after impact: %.4e (>0: leaves ground)'
          % min(vns))
    ok_all &= abs(res['energy_residual']) < 1e-6
    print('all checks passed' if ok_all else 'SOME CHECK FAILED')
    return ok_all


if __name__ == '__main__':
    if '--check' in sys.argv[1:]:
        sys.exit(0 if physics_checks() else 1)
    t0 = time.perf_counter()
    out = simulate_scipy()
    wall = time.perf_counter() - t0
    for key, val in out.items():
        if key in ('front_impacts', 'rear_impacts'):
            print('%-16s %d impacts' % (key, len(val)))
        elif isinstance(val, float):
            print('%-16s %.10g' % (key, val))
        else:
            print('%-16s %s' % (key, val))
    print('%-16s %.3f s' % ('wall_time', wall))

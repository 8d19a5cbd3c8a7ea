"""Impact (reset) map of a touchdown (paper Eq. 16-21 with the corrected J_I, docs/model.md)."""

import numpy as np
from numba import njit

from .ground import stance_normal, step_onto
from .layout import (
    D_FEET,
    D_FOOT_X,
    D_FOOT_Z,
    DGAMMA,
    DTHETA,
    EV_DIR,
    EV_FEET_AFTER,
    EV_FEET_BEFORE,
    EV_IMPULSE_N,
    EV_IMPULSE_T,
    EV_KE_LOSS,
    EV_OLD_FOOT_VN,
    EV_T,
    EV_WHEEL,
    EV_WORK_NET,
    EV_WORK_POS,
    EV_Y_AFTER,
    EV_Y_BEFORE,
    GAMMA,
    N_FEET,
    NY,
    P_ALPHA0,
    P_HUB_I,
    P_MASS,
    P_R,
    P_ROD_I,
    P_ROD_LC,
    P_ROD_M,
    THETA,
)
from .walker import kinetic_gravity, net_work, positive_work


@njit(cache=True)
def half_inertia(theta, gamma, p, half):
    """4x4 inertia matrix of half ``half`` (REAR, FRONT) in its coordinates (x, z, theta, gamma)."""
    m = p.model[P_MASS[half]]
    ml = p.model[P_ROD_M[half]]
    R = p.model[P_R]
    lc = p.model[P_ROD_LC[half]]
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
    M[2, 2] = Mt * R * R + p.model[P_HUB_I[half]]
    M[2, 3] = M[3, 2] = ml * R * lc * np.cos(theta - gamma)
    M[3, 3] = ml * lc * lc + p.model[P_ROD_I[half]]
    return M


@njit(cache=True)
def impact_map(theta, gamma, omega, nu, p, step, half):
    """Inelastic impact of one half's touching leg (paper Eq. 16-21 with docs/model.md's J_I).

    ``step`` is FORWARD (+1) for a forward touchdown (new leg at theta - 2 alpha0), BACKWARD (-1)
    for a backward one; ``half`` (REAR, FRONT) is the half whose bodies take the impulse.
    Returns (theta_new, omega_plus, nu_plus, dx_foot, dz_foot, qdot_plus, impulse) where the foot
    moves by (dx_foot, dz_foot), qdot_plus is the half's velocity in the old coordinates (its first
    two entries are the leaving foot's velocity) and impulse the ground's impulse on the new foot.
    """
    R = p.model[P_R]
    theta_n = theta - 2.0 * step * p.model[P_ALPHA0]
    M = half_inertia(theta, gamma, p, half)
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
    """Apply the impact of ``half`` in place to (y, p) and fill the event ``record``.

    Only the kinetic energy changes (positions, and so the strokes and elastic energy, do not);
    the actuator work quadratures of a driven state pass unchanged and are recorded."""
    record[EV_T] = np.nan
    record[EV_WHEEL] = half
    record[EV_DIR] = step
    for j in range(NY):
        record[EV_Y_BEFORE + j] = y[j]
    for j in range(N_FEET):
        record[EV_FEET_BEFORE + j] = p.data[D_FEET + j]
    ke0, vg0 = kinetic_gravity(y, p)
    theta_n, om, nu, dx, dz, qd_plus, impulse = impact_map(
        y[THETA[half]], y[GAMMA[half]], y[DTHETA[half]], y[DGAMMA[half]], p, step, half)
    y[THETA[half]] = theta_n
    y[DTHETA[half]] = om
    y[DGAMMA[half]] = nu
    old_nx, old_nz = stance_normal(p, half)
    p.data[D_FOOT_X[half]] += dx
    p.data[D_FOOT_Z[half]] += dz
    step_onto(p, half, step)
    new_nx, new_nz = stance_normal(p, half)
    ke1, vg1 = kinetic_gravity(y, p)
    for j in range(NY):
        record[EV_Y_AFTER + j] = y[j]
    for j in range(N_FEET):
        record[EV_FEET_AFTER + j] = p.data[D_FEET + j]
    record[EV_KE_LOSS] = ke0 - ke1
    # Along the old foot's ground normal (its velocity) and the new foot's (the impulse on it).
    record[EV_OLD_FOOT_VN] = qd_plus[0] * old_nx + qd_plus[1] * old_nz
    record[EV_IMPULSE_N] = impulse[0] * new_nx + impulse[1] * new_nz
    record[EV_IMPULSE_T] = impulse[0] * new_nz - impulse[1] * new_nx
    record[EV_WORK_POS] = positive_work(y, p)
    record[EV_WORK_NET] = net_work(y, p)

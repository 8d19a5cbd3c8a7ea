"""The ground under the walker (docs/model.md, "Uneven ground"), read from the model vector.

The plain slope is ``z = -x tan(phi)``. A terrain profile adds ``h(x)``, piecewise linear through
its knots and constant beyond the first and the last one (``numpy.interp``); its arrays follow the
model vector's fixed part (``layout.P_GROUND``). The step terrain has no profile: each wheel's
ground is the line through its stance foot parallel to the slope, ``z = -x tan(phi) + offset``,
and its next forward touchdown meets a line whose offset was drawn at its last one (the run state's
``D_OFFSET``, ``D_NEXT``, ``D_PREV``; the draws are the model vector's).

The guards on such ground are heights above it (a leg tip's, a rod top's); the plain slope keeps
its own guards (``witness``), so that its runs stay what they were to the bit.
"""

import numpy as np
from numba import njit

from .layout import (
    D_DRAWS,
    D_FOOT_X,
    D_NEXT,
    D_NORMAL_X,
    D_NORMAL_Z,
    D_OFFSET,
    D_PREV,
    FORWARD,
    N_HALVES,
    P_GROUND,
    P_N_GROUND,
    P_PHI,
    P_TAN_PHI,
    P_TERRAIN,
    TERRAIN_PROFILE,
    TERRAIN_STEPS,
)


@njit(cache=True, inline='always')
def _segment(m, n, x):
    """The index k of the profile's segment [x_k, x_k+1) holding x (a knot starts its segment):
    -1 before the first knot, n - 1 from the last one on."""
    first = P_GROUND
    if x < m[first]:
        return -1
    if x >= m[first + n - 1]:
        return n - 1
    lo = 0
    hi = n - 1  # m[x_lo] <= x < m[x_hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if m[first + mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def profile_height(m, x):
    """h(x) of the model's terrain profile [m] (0 without one): numpy.interp of its knots."""
    if m[P_TERRAIN] != TERRAIN_PROFILE:
        return 0.0 * x
    n = int(m[P_N_GROUND])
    k = _segment(m, n, x.real)
    hs = P_GROUND + n
    if k < 0:
        return m[hs] + 0.0 * x
    if k >= n - 1:
        return m[hs + n - 1] + 0.0 * x
    x0 = m[P_GROUND + k]
    x1 = m[P_GROUND + k + 1]
    h0 = m[hs + k]
    h1 = m[hs + k + 1]
    return h0 + (h1 - h0) * (x - x0) / (x1 - x0)


@njit(cache=True)
def profile_gradient(m, x):
    """h'(x) of the profile's segment under x (the segment to its right at a knot; 0 beyond the
    ends)."""
    n = int(m[P_N_GROUND])
    k = _segment(m, n, x)
    if k < 0 or k >= n - 1:
        return 0.0
    hs = P_GROUND + n
    return (m[hs + k + 1] - m[hs + k]) / (m[P_GROUND + k + 1] - m[P_GROUND + k])


@njit(cache=True)
def height_above(p, half, x, z, line):
    """How far the point (x, z) lies above the ground that matters for wheel ``half``: the
    profile's ground, or on the step terrain the line of offset ``line`` (one of the run state's
    D_OFFSET, D_NEXT, D_PREV of that wheel), measured vertically [m]."""
    m = p.model
    if m[P_TERRAIN] == TERRAIN_STEPS:
        return z + x * m[P_TAN_PHI] - p.data[line[half]]
    return z + x * m[P_TAN_PHI] - profile_height(m, x)


@njit(cache=True)
def normal_at(m, x):
    """The unit normal (nx, nz) of the ground under x: (sin psi, cos psi) with psi the local
    downhill angle, tan psi = tan(phi) - h'(x); psi = phi exactly where the profile is flat."""
    dh = profile_gradient(m, x) if m[P_TERRAIN] == TERRAIN_PROFILE else 0.0
    psi = m[P_PHI] if dh == 0.0 else np.arctan(m[P_TAN_PHI] - dh)
    return np.sin(psi), np.cos(psi)


@njit(cache=True)
def stance_normal(p, half):
    """The unit normal of the ground under ``half``'s stance foot: the plain slope's (sin phi,
    cos phi), or the run state's (a profile's segment under the foot, set at each touchdown)."""
    if p.model[P_TERRAIN] == TERRAIN_PROFILE:
        return p.data[D_NORMAL_X[half]], p.data[D_NORMAL_Z[half]]
    return np.sin(p.model[P_PHI]), np.cos(p.model[P_PHI])


@njit(cache=True)
def start_normals(p):
    """The run state's ground normals at the start, from the stance feet (a profile's segments
    under them; the step terrain's offsets and first draws are packed with the start state)."""
    if p.model[P_TERRAIN] != TERRAIN_PROFILE:
        return
    for half in range(N_HALVES):
        nx, nz = normal_at(p.model, p.data[D_FOOT_X[half]])
        p.data[D_NORMAL_X[half]] = nx
        p.data[D_NORMAL_Z[half]] = nz


@njit(cache=True)
def ran_out(p):
    """Whether the step terrain's draws ran out (a wheel drew more offsets than packed): the run
    must stop there, as at the random terrain's end (``layout.G_TERRAIN_END``)."""
    if p.model[P_TERRAIN] != TERRAIN_STEPS:
        return False
    n = p.model[P_N_GROUND]
    for half in range(N_HALVES):
        if p.data[D_DRAWS[half]] > n:
            return True
    return False


@njit(cache=True)
def _draw(p, half):
    """Wheel ``half``'s next offset on the step terrain: its next draw (rear draws first in the
    model vector, then the front's), or 0 once they run out."""
    n = int(p.model[P_N_GROUND])
    k = int(p.data[D_DRAWS[half]])
    p.data[D_NEXT[half]] = p.model[P_GROUND + half * n + k] if k < n else 0.0
    p.data[D_DRAWS[half]] = k + 1


@njit(cache=True)
def step_onto(p, half, step):
    """The run state's ground after ``half`` stepped (its foot already moved): the new foot's
    normal on a profile; on the step terrain, a forward step puts the foot on the line it was
    heading for and draws the next one, a backward step puts it back on its previous foot's."""
    m = p.model
    if m[P_TERRAIN] == TERRAIN_PROFILE:
        nx, nz = normal_at(m, p.data[D_FOOT_X[half]])
        p.data[D_NORMAL_X[half]] = nx
        p.data[D_NORMAL_Z[half]] = nz
    elif m[P_TERRAIN] == TERRAIN_STEPS:
        if step == FORWARD:
            p.data[D_PREV[half]] = p.data[D_OFFSET[half]]
            p.data[D_OFFSET[half]] = p.data[D_NEXT[half]]
            _draw(p, half)
        else:
            p.data[D_NEXT[half]] = p.data[D_OFFSET[half]]
            p.data[D_OFFSET[half]] = p.data[D_PREV[half]]

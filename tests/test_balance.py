"""The "balance" reading of the cables' natural lengths (docs/model.md, Spine): at the start the
cable tensions hold each rod still about its hub against gravity, and the prestress on top is a
true self-stress (it changes no force on any body)."""

import math

import numpy as np
import pytest

import spinewalk as sw
from spinewalk.model import dynamics as D
from spinewalk.model import geometry as G


def _at_rest(config):
    start = sw.rest_state(config)
    return sw.State(start.q, np.zeros(8))  # static: no damping force


def _rod_moments(config, tension):
    """Moments about each hub from gravity and the cables, by docs/model.md's projection formula
    Q_gamma = a (f_A,x cos g - f_A,z sin g) + L (f_T,x cos g - f_T,z sin g) + m_l g l_c sin g
    (not the cross products that geometry.py solves with)."""
    state = _at_rest(config)
    ends = G.cable_endpoints(state, config)
    d = np.array([(q - p) / np.linalg.norm(q - p) for p, q in ends])
    F = tension
    f_Tf = F[0] * d[0] - F[3] * d[3]
    f_Tr = -F[0] * d[0] + F[1] * d[1]
    f_Af = -F[1] * d[1] + F[2] * d[2]
    f_Ar = -F[2] * d[2] + F[3] * d[3]
    w, a = config.walker, config.spine.a
    out = []
    for gamma, fA, fT in ((state.q[3], f_Ar, f_Tr), (state.q[7], f_Af, f_Tf)):
        c, s = math.cos(gamma), math.sin(gamma)
        out.append(a * (fA[0] * c - fA[1] * s) + w.L * (fT[0] * c - fT[1] * s)
                   + w.m_l * w.g * w.lc * s)
    return np.array(out)


@pytest.mark.numerics
@pytest.mark.parametrize("params", [{}, {"alpha": 120, "kappa": 0.5, "a": 0.2},
                                    {"alpha": 100, "kappa": 0.3, "m_l": 2.0, "k": 200}])
def test_balance_tensions_hold_the_rods_against_gravity(params):
    """The kernel's tensions at the start (k (D - l_n), rates zero) zero both rods' moments about
    their hubs: to 1e-10 N m against moments of order m_l g l_c ~ 4 N m."""
    config = sw.make_config(natural_length="balance", **params)
    tension = D.cable_tensions(_at_rest(config), config)
    assert np.allclose(tension, G.start_tensions(config), rtol=0, atol=1e-9)
    assert np.max(np.abs(_rod_moments(config, tension))) < 1e-10
    # The rest shape's natural lengths leave gravity unbalanced: zero tension at the start.
    plain = sw.make_config(**params)
    assert np.allclose(D.cable_tensions(_at_rest(plain), plain), 0.0, atol=1e-12)
    assert np.max(np.abs(_rod_moments(plain, np.zeros(4)))) > 0.1


@pytest.mark.numerics
def test_prestress_is_a_self_stress():
    """A self-stress is internal: adding 50 N of it changes every tension but no acceleration of
    the walker (to round-off, 1e-9 of accelerations ~ 10 rad/s^2); a convex trapezoid braced by
    its diagonals carries it with all four edges in tension."""
    base = sw.make_config(natural_length="balance")
    loaded = sw.make_config(natural_length="balance", prestress=50.0)
    mode = G.self_stress(base)
    assert np.all(mode > 0) and mode.max() == 1.0
    t0 = D.cable_tensions(_at_rest(base), base)
    t1 = D.cable_tensions(_at_rest(loaded), loaded)
    assert np.allclose(t1 - t0, 50.0 * mode, rtol=0, atol=1e-8)
    for state in (_at_rest(base), sw.rest_state(base)):  # static, and the paper's rolling start
        a0 = D.accelerations(state, base)
        a1 = D.accelerations(state, loaded)
        assert np.allclose(a0, a1, rtol=0, atol=1e-9 * np.max(np.abs(a0)))


@pytest.mark.numerics
def test_balance_runs_close_their_energy_balance():
    """With tensions at the start, the elastic energy starts above 0 and the run still closes its
    energy balance (integrator check: 1e-8 of E(0) over 5 s at rtol 1e-10)."""
    traj = sw.simulate(natural_length="balance", prestress=10.0, t_end=5.0)
    assert traj.timeseries["elastic_energy"].values[0] > 0.1
    assert abs(traj.summary()["energy_residual_rel"]) < 1e-8


@pytest.mark.numerics
def test_prestress_of_the_rest_shape_is_a_pure_self_stress():
    """Prestress without the balance reading: the start tensions are exactly P times the
    self-stress, so the motion is the unstressed rest shape's (accelerations to 1e-9)."""
    plain = sw.make_config()
    stressed = sw.make_config(prestress=30.0)
    state = sw.rest_state(plain)
    assert np.allclose(D.cable_tensions(_at_rest(stressed), stressed), 30.0 * G.self_stress(plain),
                       rtol=0, atol=1e-8)
    a0, a1 = D.accelerations(state, plain), D.accelerations(state, stressed)
    assert np.allclose(a0, a1, rtol=0, atol=1e-9 * np.max(np.abs(a0)))


def test_bad_readings_are_refused():
    """Balance or prestress without stiffness, and a prestress that would need a negative natural
    length, are each one ParameterError naming the problem."""
    with pytest.raises(sw.ParameterError, match="k > 0"):
        sw.simulate(natural_length="balance", k=0.0, t_end=0.1)
    with pytest.raises(sw.ParameterError, match="prestress needs stretchy cables"):
        sw.simulate(prestress=1.0, k=0.0, t_end=0.1)
    with pytest.raises(sw.ParameterError, match=r"natural length of -49.44 m \(<= 0\)"):
        sw.simulate(natural_length="balance", prestress=5000.0, k=100.0, t_end=0.1)

"""The impact map (paper Eq. 16-21 with docs/model.md's J_I) on states taken from a real run."""

import math

import numpy as np
import pytest

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.model.dynamics import _kernel_args
from spinewalk.model.impact import front_touchdown, impact_reset, rear_touchdown


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def angular_momentum(state, cfg, wheel, point):
    """Angular momentum of half ``wheel`` about ``point``, from its bodies (not from M)."""
    w = cfg.walker
    q, qd = state.q, state.qdot
    x, z, th, ga = q[4 * wheel:4 * wheel + 4]
    vx, vz, om, nu = qd[4 * wheel:4 * wheel + 4]
    hub = np.array([x + w.R * math.sin(th), z + w.R * math.cos(th)])
    v_hub = np.array([vx + w.R * om * math.cos(th), vz - w.R * om * math.sin(th)])
    com = hub + w.lc * np.array([math.sin(ga), math.cos(ga)])
    v_com = v_hub + w.lc * nu * np.array([math.cos(ga), -math.sin(ga)])
    # theta and gamma grow clockwise in the (x, z) plane: spin = -rate in the cross's sense.
    return (w.m * _cross(hub - point, v_hub) + w.m_l * _cross(com - point, v_com)
            - w.I * om - w.Il * nu)


def pre_impact_states(traj, n=6):
    ev = traj.events
    fronts = np.flatnonzero(ev["wheel"].values == "front")[:n]
    rears = np.flatnonzero(ev["wheel"].values == "rear")[:n]
    for i in list(fronts) + list(rears):
        row = ev["state_before"].values[i]
        yield 0 if i in rears else 1, sw.State(row[:8], row[8:])


@pytest.fixture(scope="module")
def traj():
    return sw.simulate(t_end=4, output_rate=0)


@pytest.mark.numerics
def test_guards_are_zero_at_located_touchdowns(traj):
    """A touchdown is located where its guard theta - (phi + pi/N) is zero (to 1e-11 rad)."""
    for wheel, state in pre_impact_states(traj):
        guard = front_touchdown if wheel == 1 else rear_touchdown
        # Located to event_tol = 1e-12 s at rates ~2.5 rad/s: the guard is within 1e-11 rad of 0.
        assert abs(guard(state, traj.config)) < 1e-11


@pytest.mark.numerics
def test_impact_laws(traj):
    """The impact laws from first principles: the new foot is at rest after the impact, kinetic
    energy drops by what the event reports, angular momentum about the new foot is conserved (computed
    from the bodies, not from M), the new foot is on the ground one step length on, the other half is
    untouched, the old foot leaves and the ground pushes."""
    cfg = traj.config
    R, alpha0 = cfg.walker.R, cfg.walker.alpha0
    for wheel, before in pre_impact_states(traj):
        y, p = _kernel_args(before, cfg)
        th, ga, om, nu = y[2 * wheel], y[2 * wheel + 1], y[4 + 2 * wheel], y[5 + 2 * wheel]
        theta_n, om_p, nu_p, dx, dz, qd_plus, impulse = K.impact_map(th, ga, om, nu, p, 1, wheel)
        # New foot velocity, from the old coordinates' rates (J_I qdot+ = 0, Eq. 17).
        v_new = qd_plus[:2] + R * qd_plus[2] * np.array([math.cos(th) - math.cos(theta_n),
                                                         -(math.sin(th) - math.sin(theta_n))])
        assert np.max(np.abs(v_new)) < 1e-13
        assert theta_n == pytest.approx(th - 2 * alpha0, abs=1e-15)

        result = impact_reset(before, cfg, wheel)
        after = result.state
        # Kinetic energy does not rise; it drops by what the event reports.
        e0 = sw.dynamics.energy(before, cfg)
        e1 = sw.dynamics.energy(after, cfg)
        assert 0 < result.kinetic_energy_loss == pytest.approx(e0["kinetic"] - e1["kinetic"],
                                                               rel=1e-12)
        # Angular momentum of the impacting half about the new foot is conserved.
        new_foot = after.q[4 * wheel:4 * wheel + 2]
        h0 = angular_momentum(before, cfg, wheel, new_foot)
        h1 = angular_momentum(after, cfg, wheel, new_foot)
        assert h1 == pytest.approx(h0, rel=1e-12, abs=1e-14)
        # The new foot is on the ground, one step length further down the slope.
        phi = cfg.walker.phi
        assert abs(new_foot[0] * math.sin(phi) + new_foot[1] * math.cos(phi)) < 1e-12
        step = np.hypot(*(new_foot - before.q[4 * wheel:4 * wheel + 2]))
        assert step == pytest.approx(cfg.walker.step_length, rel=1e-12)
        # The other half is untouched; the old foot leaves; the ground pushes.
        other = 1 - wheel
        np.testing.assert_array_equal(after.q[4 * other:4 * other + 4],
                                      before.q[4 * other:4 * other + 4])
        np.testing.assert_array_equal(after.qdot[4 * other:4 * other + 4],
                                      before.qdot[4 * other:4 * other + 4])
        assert result.old_foot_normal_velocity > 0
        assert result.impulse_normal > 0


@pytest.mark.numerics
def test_backward_impact_moves_foot_uphill(traj):
    """A backward impact puts the new foot uphill, the leg on the forward touchdown line phi + pi/N,
    still rolling back."""
    cfg = traj.config
    wheel, state = next(pre_impact_states(traj))
    q = state.q.copy()
    qd = state.qdot.copy()
    q[4 * wheel + 2] = cfg.walker.phi - cfg.walker.alpha0  # on the backward line
    qd[4 * wheel + 2] = -1.0
    before = sw.State(q, qd)
    after = impact_reset(before, cfg, wheel, direction=-1).state
    assert after.q[4 * wheel + 2] == pytest.approx(cfg.walker.phi + cfg.walker.alpha0)
    assert after.q[4 * wheel] < before.q[4 * wheel]
    assert after.qdot[4 * wheel + 2] < 0

"""The closed-form rimless wheel (docs/model.md "Checks with known answers").

With l_c = 0 the rod's mass sits on the hub and the rod cannot turn (gravity acts at its pivot),
and with k = c = 0 nothing couples the halves: each wheel is a plain rimless wheel of mass
M = m + m_l and hub inertia I. Both start alike, so they touch down at the same instants.
"""

import math

import pytest
from scipy.integrate import quad

import spinewalk as sw


def closed_form(cfg):
    w = cfg.walker
    M = w.m + w.m_l
    J = M * w.R ** 2 + w.I
    a0 = w.alpha0
    eps = (M * w.R ** 2 * math.cos(2 * a0) + w.I) / J
    dE = 2 * M * w.g * w.R * math.sin(a0) * math.sin(w.phi)
    ke_pre = dE / (1 - eps ** 2)
    rate_pre = math.sqrt(2 * ke_pre / J)
    rate_post = eps * rate_pre

    def rate(theta):  # energy conservation in stance
        return math.sqrt(rate_post ** 2 + 2 * M * w.g * w.R / J * (math.cos(w.phi - a0)
                                                                   - math.cos(theta)))

    period, _ = quad(lambda th: 1 / rate(th), w.phi - a0, w.phi + a0, epsabs=1e-14,
                     epsrel=1e-13)
    return {"rate_post": rate_post, "period": period, "speed": w.step_length / period}


@pytest.mark.numerics
@pytest.mark.parametrize("N", [8, 10, 12])
def test_rimless_wheel_closed_form(N):
    """Against the closed-form rimless wheel (docs/model.md): step period (stance integral), speed and
    post-impact rate of the fixed point to 1e-6, both wheels touching down together."""
    traj = sw.simulate(N=N, l_c=0, k=0, c=0, output_rate=0)
    cf = closed_form(traj.config)
    s = traj.summary()
    assert s["outcome"] == "walking"
    assert s["step_period_s"] == pytest.approx(cf["period"], rel=1e-6)
    assert s["speed_mps"] == pytest.approx(cf["speed"], rel=1e-6)
    ev = traj.events
    last = ev.isel(event=-1)
    rate_after = float(last["state_after"].sel(coordinate="dtheta_f" if last["wheel"] == "front"
                                                else "dtheta_r"))
    assert rate_after == pytest.approx(cf["rate_post"], rel=1e-6)
    # Identical, uncoupled wheels touch down together: both resets happen at each instant.
    times = ev["time"].values
    assert s["n_steps_front"] == s["n_steps_rear"] > 50
    assert abs(times[0::2] - times[1::2]).max() < 1e-9

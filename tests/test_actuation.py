"""The actuated spine (docs/model.md, "Actuated spine"): cable law with strokes, the sine and phase
controllers, the ramp-in, actuator power and work, the energy balance, cost of transport, the
parameters and their errors, and the gait analysis of the phase-controlled walker."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import spinewalk as sw
from helpers import (
    assert_driven_balance_closes,
    assert_driven_cycle_jacobian_is_exact,
    assert_work_integrates_power,
)
from spinewalk import _kernel as K
from spinewalk import dynamics, geometry
from spinewalk.analysis import gait
from spinewalk.cli import app

SHORT = dict(t_end=4.0, output_rate=100.0)
ACTUATION_NAMES = ("controller", "A_top", "A_front", "A_bottom", "A_rear", "psi_top",
                   "psi_front", "psi_bottom", "psi_rear", "f", "t_ramp")


def ramp(t, t_ramp):
    """docs/model.md's ramp-in r(t) and dr/dt, written out again here (not the kernel's)."""
    t = np.asarray(t, dtype=float)
    if t_ramp == 0:
        return np.ones_like(t), np.zeros_like(t)
    w = math.pi / t_ramp
    inside = t < t_ramp
    return (np.where(inside, 0.5 * (1 - np.cos(w * t)), 1.0),
            np.where(inside, 0.5 * w * np.sin(w * t), 0.0))


def sine_strokes(t, config):
    """u_j(t) = r(t) A_j sin(2 pi f t + psi_j) and its exact rate, (n, 4) each."""
    a = config.actuation
    t = np.asarray(t, dtype=float)[:, None]
    r, dr = ramp(t, a.t_ramp)
    arg = 2 * math.pi * a.f * t + np.array(a.phases)
    amp = np.array(a.amplitudes)
    return r * amp * np.sin(arg), dr * amp * np.sin(arg) + r * amp * np.cos(arg) * 2 * math.pi * a.f


# ---- (a) zero amplitudes are the passive walker -------------------------------------------------


@pytest.mark.parametrize("controller", ["sine", "phase"])
def test_zero_amplitudes_are_the_passive_walker_to_the_bit(controller):
    """Independent fact: u = 0 makes the actuated cable law the passive one (docs/model.md). With
    every amplitude 0 the controller still runs (phases, frequency and ramp set), and the run is
    the passive run to the last bit: summary, states and energies."""
    passive = sw.simulate(**SHORT)
    driven = sw.simulate(controller=controller, f=3.0, t_ramp=1.0, psi_top=0.3, psi_front=-1.0,
                         psi_bottom=2.0, psi_rear=0.7, **SHORT)
    assert not driven.config.actuation.driven
    assert driven.summary() == passive.summary()
    assert driven.raw.out_y.tobytes() == passive.raw.out_y.tobytes()
    assert driven.raw.events.tobytes() == passive.raw.events.tobytes()
    a, b = driven.timeseries, passive.timeseries
    for name in ("total_energy", "tension", "normal_force"):
        assert a[name].values.tobytes() == b[name].values.tobytes()
    assert not np.any(a["stroke"].values) and not np.any(a["actuator_power"].values)


# ---- (b) the energy balance with actuation ------------------------------------------------------

# A seeded list of controllers (every cable, both controllers, with and without ramp). Linear
# cables are smooth between impacts, so the balance closes to the integrator's accuracy as for the
# passive walker (1e-8, tests/test_energy.py); max(P, 0) is not in the balance.
RANDOM_CONTROLLERS = [
    dict(controller="sine", A_top=0.02, A_bottom=-0.01, psi_top=0.4, psi_bottom=1.3, f=2.2,
         t_ramp=1.0),
    dict(controller="sine", A_front=0.015, A_rear=0.01, psi_front=2.0, psi_rear=-0.5, f=3.7,
         t_ramp=0.0),
    dict(controller="phase", A_bottom=0.01, A_top=0.005, psi_bottom=-0.8, psi_top=2.5,
         t_ramp=0.5),
    dict(controller="phase", A_front=0.01, A_rear=-0.01, A_top=0.003, psi_front=1.0, t_ramp=0.0),
]
BALANCE_TOL = 1e-8


@pytest.mark.parametrize("params", RANDOM_CONTROLLERS)
def test_energy_balance_closes_with_actuation(params):
    """E(t) - E(0) + impact losses + damping losses - W_net = 0 (docs/model.md): nothing enforces
    it, W_net is an integrated state, so it checks the integrator; it closes to 1e-8 of E(0) at the
    end and at every sample, while the actuators really do work (W+ > 0.05 J, and W_net(t) far
    above the tolerance)."""
    traj = sw.simulate(t_end=3.0, output_rate=200.0, **params)
    assert traj.n_steps(1) >= 3
    assert_driven_balance_closes(traj, BALANCE_TOL)


@pytest.mark.numerics
def test_energy_balance_with_tension_only_cables():
    """Tension-only cables with strokes: the slack/taut and clip switches move with the stroke;
    the balance closes to the tension-only bound of tests/test_energy.py (2e-7)."""
    traj = sw.simulate(cable="tension_only", alpha=90, kappa=0.65, controller="phase",
                       A_bottom=0.01, A_top=0.01, psi_top=1.0, t_end=3.0, output_rate=0)
    s = traj.summary()
    assert s["actuator_work_J"] > 0.01
    assert abs(s["energy_residual_rel"]) < 2e-7


# ---- (c) the work is the integral of the power --------------------------------------------------


@pytest.mark.numerics
def test_actuator_work_is_the_integral_of_the_power_from_strokes_and_forces():
    """Independent fact: W+ = sum_j int max(P_j, 0) dt and W_net = sum_j int P_j dt with
    P_j = -F_j du_j/dt (docs/model.md). The strokes and their rates are recomputed here from the
    controller's formula (ramp derivative included); the forces are the time series' tensions.
    The work the kernel integrated over each interval of a 2.5 kHz grid is compared with the
    trapezoid rule on 5 kHz samples, over the intervals without an impact (where the force jumps).
    Tolerance: the trapezoid's error is O(h^2) there, smooth parts and kinks of max(P, 0) alike, so
    it is about a third of its change from the 2.5 kHz rule; allowed: that change itself."""
    traj = sw.simulate(controller="sine", A_bottom=0.02, A_top=0.01, psi_top=1.0, f=2.5,
                       t_ramp=0.8, t_end=2.0, output_rate=5000.0)
    ts = traj.timeseries
    t = ts["time"].values
    u, du = sine_strokes(t, traj.config)
    np.testing.assert_allclose(ts["stroke"].values, u, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ts["stroke_rate"].values, du, rtol=0, atol=1e-13)
    power = -ts["actuator_force"].values * du
    np.testing.assert_allclose(ts["actuator_power"].values, power, rtol=1e-12, atol=1e-12)
    assert_work_integrates_power(traj, power, least=0.1, tight=1e-5)  # 2.5 kHz against 5


@pytest.mark.numerics
def test_phase_controller_strokes_follow_the_front_wheel():
    """Independent fact: the phase controller's stroke is A sin(2 pi s + psi) with the gait phase
    s = (theta_f - (phi - alpha0)) / (2 alpha0), its rate A cos(..) pi dtheta_f / alpha0 (times the
    ramp), recomputed here from the time series' theta_f and dtheta_f; it is continuous across
    front touchdowns (s jumps from 1 to 0)."""
    traj = sw.simulate(controller="phase", A_bottom=0.01, psi_bottom=0.5, t_ramp=0.6,
                       t_end=2.0, output_rate=1000.0)
    ts, w = traj.timeseries, traj.config.walker
    t = ts["time"].values
    theta_f, dtheta_f = ts["theta"].values[:, 1], ts["dtheta"].values[:, 1]
    s = (theta_f - (w.phi - w.alpha0)) / (2 * w.alpha0)
    r, dr = ramp(t, 0.6)
    arg = 2 * math.pi * s + 0.5
    u = r * 0.01 * np.sin(arg)
    du = dr * 0.01 * np.sin(arg) + r * 0.01 * np.cos(arg) * math.pi * dtheta_f / w.alpha0
    np.testing.assert_allclose(ts["stroke"].values[:, 2], u, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ts["stroke_rate"].values[:, 2], du, rtol=0, atol=1e-12)
    assert not np.any(ts["stroke"].values[:, [0, 1, 3]])
    # Continuity across a front touchdown: the strokes just before and after are equal.
    ev = traj.events
    front = (ev["wheel"].values == "front") & (ev["direction"].values == 1)
    before = ev["state_before"].values[front][0]
    after = ev["state_after"].values[front][0]
    t_td = float(ev["time"].values[front][0])
    u_before = dynamics.strokes(sw.State(before[:8], before[8:]), traj.config, t_td)[0]
    u_after = dynamics.strokes(sw.State(after[:8], after[8:]), traj.config, t_td)[0]
    assert u_before[2] != 0
    assert u_after[2] == pytest.approx(u_before[2], abs=1e-14)


# ---- (d) the cable law with a stroke, the wheels held still -------------------------------------


@pytest.mark.numerics
def test_cable_law_with_a_stroke_on_a_still_walker():
    """Independent fact: F_j = k (D_j - l_j - u_j) + c (dD_j/dt - du_j/dt) (docs/model.md). With the
    walker still (dD/dt = 0) and bent out of its rest shape, the tension is k (D - l_n - u) - c du,
    with D from geometry.cable_lengths and l_n from the rest shape; tension-only cables clip at 0."""
    config = sw.make_config(k=400.0, c=7.0)
    start = sw.rest_state(config)
    q = start.q.copy()
    q[3] += 0.05  # lean the rear rod: the cables stretch or shorten
    q[7] -= 0.02
    still = sw.State(q, np.zeros(8))
    D = geometry.cable_lengths(still, config)
    ln = sw.natural_lengths(config)
    u = np.array([0.01, -0.02, 0.03, 0.0])
    du = np.array([0.1, 0.0, -0.2, 0.05])
    expected = 400.0 * (D - ln - u) + 7.0 * (0.0 - du)
    got = dynamics.cable_tensions(still, config, stroke=u, stroke_rate=du)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-10)
    # No stroke: the passive law k (D - l_n) on a still walker.
    np.testing.assert_allclose(dynamics.cable_tensions(still, config), 400.0 * (D - ln),
                               rtol=1e-12, atol=1e-10)
    slack = dynamics.cable_tensions(still, config.replace(cable="tension_only"), stroke=u,
                                    stroke_rate=du)
    stretch = D - ln - u
    np.testing.assert_allclose(slack, np.where(stretch > 0, np.maximum(expected, 0), 0),
                               rtol=1e-12, atol=1e-10)
    assert np.any(stretch < 0) and np.any(slack > 0)  # both branches are exercised


@pytest.mark.numerics
def test_controller_strokes_and_ramp_on_a_still_walker():
    """The sine controller's strokes at time t are r(t) A sin(2 pi f t + psi), with the ramp
    r(t_ramp / 2) = 1/2, and the tensions of the still walker follow the cable law with them;
    the actuator power is -F du/dt."""
    config = sw.make_config(controller="sine", A_top=0.01, A_bottom=-0.02, psi_bottom=0.4,
                            f=1.5, t_ramp=2.0)
    still = sw.State(sw.rest_state(config).q, np.zeros(8))
    D = geometry.cable_lengths(still, config)
    ln = sw.natural_lengths(config)
    for t in (0.0, 0.37, 1.0, 2.5):
        u, du = dynamics.strokes(still, config, t)
        u_ref, du_ref = sine_strokes([t], config)
        np.testing.assert_allclose(u, u_ref[0], rtol=0, atol=1e-16)
        np.testing.assert_allclose(du, du_ref[0], rtol=0, atol=1e-15)
        F = dynamics.cable_tensions(still, config, t)
        np.testing.assert_allclose(F, 500.0 * (D - ln - u) - 5.0 * du, rtol=0, atol=1e-10)
        np.testing.assert_allclose(dynamics.actuator_powers(still, config, t), -F * du, rtol=1e-14)
    assert dynamics.strokes(still, config, 0.0)[0].tolist() == [0.0] * 4  # the ramp starts at 0
    assert dynamics.strokes(still, config, 1.0)[0][0] == pytest.approx(
        0.5 * 0.01 * math.sin(2 * math.pi * 1.5), rel=1e-14)
    # The elastic energy uses the stroked natural lengths.
    e = dynamics.energy(still, config, 1.0)["elastic"]
    assert e == pytest.approx(0.5 * 500.0 * np.sum((D - ln - dynamics.strokes(still, config, 1.0)[0])
                                                   ** 2), rel=1e-12)


# ---- (e) cost of transport ----------------------------------------------------------------------


@pytest.mark.numerics
def test_passive_cost_of_transport_and_specific_resistance(default_run):
    """Independent fact (docs/model.md): a passive walker does no actuator work (COT = 0), and over
    whole periods of a periodic gait on slope phi the state at the window's end is its start moved
    Dx down the slope, so gravity did M g Dx sin(phi): specific resistance = sin(phi) = 0.0998.
    Tolerance: the period-1 gait repeats to gait_tol = 1e-6 rad, rad/s over the window, which moves
    the heights by at most (R + L) 1e-6 m, i.e. ~1e-6 of Dx sin(phi) ~ 0.38 m: 2e-6 relative."""
    s = default_run.summary()
    assert s["gait_period"] == 1
    assert s["cot"] == 0.0 and s["actuator_work_J"] == 0.0 and s["actuator_net_work_J"] == 0.0
    assert s["specific_resistance"] == pytest.approx(math.sin(0.1), rel=2e-6)


@pytest.mark.numerics
def test_cost_of_transport_of_a_driven_walker_over_the_window():
    """COT = dW+ / (M g Dx) over the window of the speed (the last 10 front steps), recomputed from
    the time series' accumulated work and hub positions at the window's two front impacts."""
    traj = sw.simulate(controller="phase", A_bottom=0.005, t_end=12.0, output_rate=0)
    s = traj.summary()
    ev = traj.raw.events
    rows = ev[(ev[:, K.EV_WHEEL] == 1) & (ev[:, K.EV_DIR] == 1)][[-11, -1]]
    w = traj.config.walker
    feet, y = rows[:, K.EV_FEET_AFTER_COLS], rows[:, K.EV_Y_AFTER_COLS]
    hx = 0.5 * (feet[:, 0] + w.R * np.sin(y[:, 0]) + feet[:, 2] + w.R * np.sin(y[:, 2]))
    hz = 0.5 * (feet[:, 1] + w.R * np.cos(y[:, 0]) + feet[:, 3] + w.R * np.cos(y[:, 2]))
    dx = (hx[1] - hx[0]) * math.cos(w.phi) - (hz[1] - hz[0]) * math.sin(w.phi)
    assert dx == pytest.approx(s["speed_mps"] * 10 * s["step_period_s"], rel=1e-12)
    work = rows[1, K.EV_WORK_POS] - rows[0, K.EV_WORK_POS]
    M = 2 * (w.m + w.m_l)
    assert s["cot"] == pytest.approx(work / (M * w.g * dx), rel=1e-12)
    assert 0 < s["cot"] < s["actuator_work_J"] / (M * w.g * dx)  # the window is part of the run
    # Gravity's work from the recorded states, E_g as in docs/model.md's Energy section.
    zr, zf = feet[:, 1] + w.R * np.cos(y[:, 0]), feet[:, 3] + w.R * np.cos(y[:, 2])
    Eg = w.g * ((w.m + w.m_l) * (zr + zf) + w.m_l * w.lc * (np.cos(y[:, 1]) + np.cos(y[:, 3])))
    assert s["specific_resistance"] == pytest.approx((Eg[0] - Eg[1] + work) / (M * w.g * dx),
                                                     rel=1e-12)


# ---- (f) parameters and their errors ------------------------------------------------------------


def test_actuation_parameters_by_name_everywhere(tmp_path):
    """The actuation parameters have the same names in Python, TOML ([actuation] table or flat) and
    on the command line, and belong to the Actuation section."""
    assert all(sw.params.FIELDS[n] == "actuation" for n in ACTUATION_NAMES)
    a = sw.Actuation()
    assert (a.controller, a.f, a.t_ramp, a.amplitudes) == ("none", 2.0, 2.0, (0.0,) * 4)
    path = tmp_path / "drive.toml"
    path.write_text('[actuation]\ncontroller = "sine"\nA_bottom = 0.01\npsi_top = 0.5\nf = 3.0\n'
                    '[walker]\nphi = 0.05\n')
    config = sw.make_config(**sw.load_toml(path))
    assert config.actuation.controller == "sine" and config.actuation.A_bottom == 0.01
    assert config.actuation.driven and config.flat()["f"] == 3.0 and config.walker.phi == 0.05
    assert sw.params.parse_assignment("controller=phase") == ("controller", "phase")
    assert sw.simulate(actuation=sw.Actuation(controller="phase", A_top=0.01), t_end=0.5,
                       output_rate=0).config.actuation.A_top == 0.01


BAD = [
    (dict(A_top=0.6, controller="sine"), ["A_top", "0.579555"]),  # l_1 = 0.5796 m by default
    (dict(A_bottom=-2.4, controller="phase"), ["A_bottom", "2.31822"]),
    (dict(A_front=0.01), ["A_front", "controller"]),  # amplitudes without a controller
    (dict(controller="sine", f=0.0), ["f > 0"]),
    (dict(controller="sine", f=-1.0), ["f > 0"]),
    (dict(t_ramp=-1.0), ["t_ramp", "[0, 100000]"]),
    (dict(controller="feedback"), ["controller"]),
    (dict(psi_rear=float("nan")), ["psi_rear"]),
]


@pytest.mark.parametrize("params, words", BAD)
def test_bad_actuation_values_are_one_parameter_error(params, words):
    """Strokes that could make a natural length negative (|A_j| >= l_j), amplitudes without a
    controller, f <= 0 with sine, a negative ramp time, an unknown controller, NaN: one
    ParameterError naming the field (docs/model.md, Parameters)."""
    with pytest.raises(sw.ParameterError) as info:
        sw.make_config(**params)
    for word in words:
        assert word in str(info.value), (word, str(info.value))


@pytest.mark.parametrize("params, words", BAD[:6])
def test_bad_actuation_values_on_the_command_line(params, words, monkeypatch):
    """The same values on the command line: exit code 2, one line on stderr, before any run."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the run started before the input was refused")

    monkeypatch.setattr(sys.modules["spinewalk.simulate"], "simulate", forbidden)
    args = ["simulate"]
    for name, value in params.items():
        args += ["--set", f"{name}={value}"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), lines
    for word in words:
        assert word in lines[0]


# ---- (g) the phase controller's limit cycle -----------------------------------------------------


@pytest.mark.numerics
def test_phase_controller_limit_cycle_and_exact_jacobian():
    """The phase controller keeps the walker autonomous (docs/model.md), so the gait analysis finds
    its limit cycle after the ramp on the paper's slope, and the variational Jacobian (complex steps
    through the strokes' dependence on theta_f, dtheta_f) agrees with central differences of the
    map within their own error (h^2 truncation: abs(J(h) - J(2h)), docs/gait.md), ~3e-7 here. The
    controller really changes the cycle: its Jacobian differs from the passive one by >> that."""
    c = assert_driven_cycle_jacobian_is_exact(
        sw.make_config(controller="phase", A_bottom=0.005, t_end=20.0))
    assert c.stable
    # A run started on the cycle (no ramp) stays on it: the fixed point returns after 10 steps.
    traj = sw.simulate(c.config.replace(t_end=6.0, output_rate=0, t_ramp=0.0), state=c.state)
    assert np.max(np.abs(traj.poincare()[-1, :7] - c.fixed_point)) < 1e-8


def test_sine_controller_has_no_return_map():
    """The sine controller is clocked by time: the walker is not autonomous, and the return map
    (hence limit cycles) is refused with a ParameterError."""
    config = sw.make_config(controller="sine", A_bottom=0.005)
    with pytest.raises(sw.ParameterError, match="not autonomous"):
        gait.ReturnMap(config, 1.0)
    with pytest.raises(sw.ParameterError, match="not autonomous"):
        gait.limit_cycle(config)
    result = CliRunner().invoke(app, ["gait", "--set", "controller=sine", "--set", "A_top=0.01"])
    assert result.exit_code == 2 and "not autonomous" in result.stderr


def test_animation_draws_the_strokes():
    """The animation's cable widths follow the strokes (a cable reeled in, u < 0, is drawn wider
    than at rest, one paid out narrower) and its label prints them in mm; a passive run's cables
    all have the rest width."""
    from spinewalk.plots import animation

    traj = sw.simulate(controller="sine", A_bottom=0.01, A_top=-0.01, f=2.0, t_ramp=0.0,
                       t_end=0.3, output_rate=100.0)
    i = 5  # t = 0.05 s: u = A sin(0.2 pi) > 0 for the bottom cable, < 0 for the top one
    geo = animation.walker_geometry(traj, i)
    np.testing.assert_allclose(geo["stroke"], traj.timeseries["stroke"].values[i])
    widths = animation.cable_widths(traj, geo["stroke"])
    assert widths[0] > animation.CABLE_WIDTH > widths[2]
    assert widths[1] == widths[3] == animation.CABLE_WIDTH
    u_bottom = 1e3 * geo["stroke"][2]
    assert f"bottom {u_bottom:+.1f}" in animation.stroke_text(geo["stroke"]) and u_bottom > 1
    passive = sw.simulate(t_end=0.1, output_rate=100.0)
    assert np.all(animation.cable_widths(passive, np.zeros(4)) == animation.CABLE_WIDTH)

"""The hinge-torque actuators between each rod and its wheel (docs/model.md, "Hinge torques"):
the torque law and its controllers, the generalised forces (+tau on the rod, -tau on the wheel)
and the ground reaction, the hinge power and work, the energy balance, the parameters and their
errors, and the gait analysis of a phase-controlled hinge drive."""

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
from spinewalk import dynamics
from spinewalk.cli import app

SHORT = dict(t_end=4.0, output_rate=100.0)
HINGE_NAMES = ("T_rear", "T_front", "psi_T_rear", "psi_T_front")


def ramp(t, t_ramp):
    """docs/model.md's ramp-in r(t), written out again here (not the kernel's)."""
    t = np.asarray(t, dtype=float)
    if t_ramp == 0:
        return np.ones_like(t)
    return np.where(t < t_ramp, 0.5 * (1 - np.cos(math.pi * t / t_ramp)), 1.0)


def sine_torques(t, config):
    """tau_i(t) = r(t) T_i sin(2 pi f t + psi_T,i), (n, 2): rear, front."""
    a = config.actuation
    t = np.asarray(t, dtype=float)[:, None]
    arg = 2 * math.pi * a.f * t + np.array(a.torque_phases)
    return ramp(t, a.t_ramp) * np.array(a.torques) * np.sin(arg)


# ---- zero torques are the passive walker --------------------------------------------------------


@pytest.mark.parametrize("controller", ["sine", "phase"])
def test_zero_torques_are_the_passive_walker_to_the_bit(controller):
    """Independent fact: tau = 0 adds nothing to the generalised forces (docs/model.md). With both
    torque amplitudes 0 and the controller running (torque phases, frequency and ramp set), the run
    is the run with controller = none to the last bit: summary, states, events, energies."""
    passive = sw.simulate(controller="none", **SHORT)
    driven = sw.simulate(controller=controller, f=3.0, t_ramp=1.0, psi_T_rear=0.3,
                         psi_T_front=-2.0, **SHORT)
    assert not driven.config.actuation.driven
    assert driven.summary() == passive.summary()
    assert driven.raw.out_y.tobytes() == passive.raw.out_y.tobytes()
    assert driven.raw.events.tobytes() == passive.raw.events.tobytes()
    a, b = driven.timeseries, passive.timeseries
    for name in ("total_energy", "tension", "normal_force", "tangential_force"):
        assert a[name].values.tobytes() == b[name].values.tobytes()
    assert not np.any(a["hinge_torque"].values) and not np.any(a["hinge_power"].values)


# ---- the generalised forces and the ground reaction ---------------------------------------------


def full_coordinate_half(config, q, qd, half, tau):
    """One half's accelerations (ddtheta, ddgamma) and ground force (lambda_x, lambda_z) from a
    hand-built constrained Lagrangian in other coordinates than the kernel's: the hub position
    (X, Z), the wheel angle theta and the rod angle gamma, with the foot pinned by
    X - R sin(theta) = const, Z - R cos(theta) = const. The wheel's inertia is I about its hub, the
    rod's COM is at the hub + l_c (sin gamma, cos gamma); the hinge torque's virtual work is
    tau (d gamma - d theta). The KKT system [M -J^T; J 0] [qdd; lambda] = [Q - h; -Jdot qd] is
    solved with numpy. No cables (k = c = 0), so the torque and gravity are the only forces."""
    w = config.walker
    th, ga = q[4 * half + 2], q[4 * half + 3]
    om, nu = qd[4 * half + 2], qd[4 * half + 3]
    Mt, ml, lc, R = w.m + w.m_l, w.m_l, w.lc, w.R
    M = np.array([[Mt, 0, 0, ml * lc * np.cos(ga)],
                  [0, Mt, 0, -ml * lc * np.sin(ga)],
                  [0, 0, w.I, 0],
                  [ml * lc * np.cos(ga), -ml * lc * np.sin(ga), 0, ml * lc ** 2 + w.Il]])
    h = np.array([-ml * lc * nu ** 2 * np.sin(ga), -ml * lc * nu ** 2 * np.cos(ga), 0, 0])
    Q = np.array([0, -Mt * w.g, -tau, tau + ml * w.g * lc * np.sin(ga)])
    J = np.array([[1, 0, -R * np.cos(th), 0], [0, 1, R * np.sin(th), 0]])
    Jdot_qd = np.array([R * np.sin(th) * om ** 2, R * np.cos(th) * om ** 2])
    kkt = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate([Q - h, -Jdot_qd]))
    return sol[2:4], sol[4:]


@pytest.mark.numerics
def test_hinge_torque_accelerations_and_ground_reaction_from_a_full_coordinate_model():
    """Independent fact: a hinge torque is internal to its half, +tau on the rod's angle and -tau
    on the wheel's, and a couple adds no force: the ground reaction changes only through the
    accelerations. The kernel's reduced 2x2 equations and its momentum-balance ground reaction
    agree with a KKT solve of the constrained full-coordinate Lagrangian (other coordinates, built
    here) at a moving, bent state, to rounding (1e-12 relative: both are a few flops on O(10)
    numbers). The torque really matters: the accelerations move by more than 1 rad/s^2."""
    config = sw.make_config(k=0.0, c=0.0, phi=0.05, controller="sine", f=1.0, t_ramp=0.0,
                            T_rear=1.3, T_front=-0.7, psi_T_rear=math.pi / 2,
                            psi_T_front=math.pi / 2)
    start = sw.rest_state(config)
    q, qd = start.q.copy(), start.qdot.copy()
    q[[2, 3, 7]] += [0.05, 0.2, -0.1]
    qd[[3, 7]] = [0.7, -0.4]
    state = sw.State(q, qd)
    np.testing.assert_allclose(dynamics.hinge_torques(state, config), [1.3, -0.7], rtol=1e-15)
    acc = dynamics.accelerations(state, config)
    ground = dynamics.ground_reactions(state, config)
    passive_acc = dynamics.accelerations(state, config.replace(T_rear=0.0, T_front=0.0))
    phi = config.walker.phi
    e_n, e_t = np.array([np.sin(phi), np.cos(phi)]), np.array([np.cos(phi), -np.sin(phi)])
    for half, tau in enumerate((1.3, -0.7)):
        ref_acc, lam = full_coordinate_half(config, q, qd, half, tau)
        np.testing.assert_allclose(acc[2 * half:2 * half + 2], ref_acc, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ground[half], [lam @ e_n, lam @ e_t], rtol=1e-12, atol=1e-12)
        assert np.max(np.abs(acc[2 * half:2 * half + 2] - passive_acc[2 * half:2 * half + 2])) > 1
    # The torque's own effect is the mass matrix's inverse applied to (-tau, +tau): linear in tau.
    w = config.walker
    M12 = w.m_l * w.R * w.lc * np.cos(q[2] - q[3])
    M = np.array([[(w.m + w.m_l) * w.R ** 2 + w.I, M12], [M12, w.m_l * w.lc ** 2 + w.Il]])
    np.testing.assert_allclose(acc[:2] - passive_acc[:2], np.linalg.solve(M, [-1.3, 1.3]),
                               rtol=1e-10, atol=1e-12)


@pytest.mark.numerics
def test_hinge_powers_on_a_moving_state():
    """P_i = tau_i (dgamma_i/dt - dtheta_i/dt) (docs/model.md), and the phase controller's torque
    is r T sin(2 pi s + psi_T) with the front wheel's gait phase s."""
    config = sw.make_config(controller="phase", t_ramp=0.0, T_rear=0.8, T_front=0.5,
                            psi_T_rear=0.4, psi_T_front=-1.1)
    start = sw.rest_state(config)
    qd = start.qdot.copy()
    qd[[3, 7]] = [0.3, -0.9]
    state = sw.State(start.q, qd)
    w = config.walker
    s = (start.q[6] - (w.phi - w.alpha0)) / (2 * w.alpha0)
    tau = np.array([0.8 * math.sin(2 * math.pi * s + 0.4), 0.5 * math.sin(2 * math.pi * s - 1.1)])
    np.testing.assert_allclose(dynamics.hinge_torques(state, config), tau, rtol=1e-14)
    np.testing.assert_allclose(dynamics.hinge_powers(state, config),
                               tau * (qd[[3, 7]] - qd[[2, 6]]), rtol=1e-14)


# ---- the energy balance with hinge torques ------------------------------------------------------


def random_hinge_controllers(n=5, seed=12):
    """Seeded random hinge drives: both controllers, ramp or not, |T| <= 1.5 N m, one also with
    a cable stroke (cables and hinges in one run)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        params = dict(controller=("sine", "phase")[i % 2], T_rear=float(rng.uniform(-1.5, 1.5)),
                      T_front=float(rng.uniform(-1.5, 1.5)),
                      psi_T_rear=float(rng.uniform(0, 2 * math.pi)),
                      psi_T_front=float(rng.uniform(0, 2 * math.pi)),
                      f=float(rng.uniform(1.5, 4.0)), t_ramp=float(rng.choice([0.0, 0.7])))
        if i == n - 1:
            params.update(A_bottom=0.01, psi_bottom=1.0)
        out.append(params)
    return out


BALANCE_TOL = 1e-8


@pytest.mark.parametrize("params", random_hinge_controllers())
def test_energy_balance_closes_with_hinge_torques(params):
    """E(t) - E(0) + impact losses + damping losses - W_net = 0 with the hinges' work in W_net
    (docs/model.md): nothing enforces it, so it checks the integrator and the generalised forces
    (a torque entering the rod and the wheel unequally would do work the balance does not see). It
    closes to 1e-8 of E(0) at the end and at every sample, while the hinges really do work."""
    traj = sw.simulate(t_end=3.0, output_rate=200.0, **params)
    assert traj.n_steps(1) >= 2
    assert_driven_balance_closes(traj, BALANCE_TOL)


# ---- the work is the integral of the power ------------------------------------------------------


@pytest.mark.numerics
def test_hinge_work_is_the_integral_of_torque_times_relative_rate():
    """Independent fact: W+ = sum_i int max(P_i, 0) dt and W_net = sum_i int P_i dt with
    P_i = tau_i (dgamma_i/dt - dtheta_i/dt) (docs/model.md). The torques are recomputed here from
    the sine controller's formula (ramp included), the relative rates from the time series'
    dgamma - dtheta. The work the kernel integrated over each interval of a 2.5 kHz grid is
    compared with Simpson-like refinement: the trapezoid rule on 5 kHz samples ("fine") against
    2.5 kHz ("coarse"), over the intervals without an impact (where the rates jump). The
    trapezoid's error is O(h^2), kinks of max(P, 0) included, so the fine rule's error is about a
    third of its change from the coarse one; allowed: that change itself."""
    traj = sw.simulate(controller="sine", T_rear=0.8, T_front=-0.6, psi_T_rear=0.5,
                       psi_T_front=2.0, f=2.5, t_ramp=0.8, t_end=2.0, output_rate=5000.0)
    ts = traj.timeseries
    t = ts["time"].values
    tau = sine_torques(t, traj.config)
    np.testing.assert_allclose(ts["hinge_torque"].values, tau, rtol=0, atol=1e-14)
    rel = ts["dgamma"].values - ts["dtheta"].values
    power = tau * rel
    np.testing.assert_allclose(ts["hinge_power"].values, power, rtol=1e-12, atol=1e-12)
    assert np.any(power > 0) and np.any(power < 0)  # both signs: max(P, 0) has kinks
    assert_work_integrates_power(traj, power, least=0.05, tight=1e-4)


# ---- parameters and their errors ----------------------------------------------------------------


def test_hinge_parameters_by_name_everywhere(tmp_path):
    """The hinge parameters belong to the Actuation section, with the same names in TOML and on
    the command line; defaults are 0 (no torque)."""
    assert all(sw.params.FIELDS[n] == "actuation" for n in HINGE_NAMES)
    a = sw.Actuation()
    assert a.torques == (0.0, 0.0) and a.torque_phases == (0.0, 0.0) and not a.driven
    path = tmp_path / "hinge.toml"
    path.write_text('[actuation]\ncontroller = "phase"\nT_front = 0.5\npsi_T_front = 1.0\n')
    config = sw.make_config(**sw.load_toml(path))
    assert config.actuation.torques == (0.0, 0.5) and config.actuation.driven_actuators == (5,)
    assert sw.params.parse_assignment("T_rear=0.25") == ("T_rear", 0.25)


BAD = [
    (dict(T_rear=0.5), ["T_rear", "controller"]),  # torques without a controller
    (dict(T_front=-0.2, A_top=0.01), ["T_front", "A_top", "controller"]),  # one message for both
    (dict(controller="phase", T_rear=2e4), ["T_rear", "10000"]),
    (dict(controller="phase", psi_T_front=float("inf")), ["psi_T_front"]),
]


@pytest.mark.parametrize("params, words", BAD)
def test_bad_hinge_values_are_one_parameter_error(params, words):
    """Torque amplitudes with controller = none (alone or with stroke amplitudes), a torque out of
    its range, a non-finite phase: one ParameterError naming the fields."""
    with pytest.raises(sw.ParameterError) as info:
        sw.make_config(**params)
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_bad_hinge_values_on_the_command_line(monkeypatch):
    """On the command line: exit code 2, one line on stderr, before any run."""

    def forbidden(*args, **kwargs):
        raise AssertionError("the run started before the input was refused")

    monkeypatch.setattr(sys.modules["spinewalk.simulate"], "simulate", forbidden)
    result = CliRunner().invoke(app, ["simulate", "--set", "T_rear=0.5"])
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "T_rear" in lines[0], lines


# ---- the phase-controlled hinge drive's limit cycle ---------------------------------------------


def test_phase_hinge_drive_limit_cycle_and_exact_jacobian():
    """A phase-controlled hinge drive keeps the walker autonomous (docs/model.md), so the gait
    analysis finds its limit cycle on the paper's slope, and the variational Jacobian (complex
    steps through the torques' dependence on theta_f) agrees with central differences of the map
    within their own error (h^2 truncation: abs(J(h) - J(2h)), docs/gait.md). The drive really
    changes the cycle: its Jacobian differs from the passive one by far more than that."""
    assert_driven_cycle_jacobian_is_exact(
        sw.make_config(controller="phase", T_rear=0.2, psi_T_rear=1.0, t_end=20.0))

"""Driven extra cables (docs/model.md, "General spine", Driven extra cables): an extra cable
with a stroke amplitude A is actuated like the four cables, by the same controller and ramp."""

import json
import math
import re
import tomllib

import numpy as np
import pytest

import spinewalk as sw
from helpers import assert_driven_cycle_jacobian_is_exact
from spinewalk import ParameterError
from spinewalk import _kernel as K
from spinewalk.model.geometry import natural_lengths
from test_general_spine import _same_raw

HUB = {"from": "rear:H", "to": "front:H", "k": 300.0, "c": 3.0}
SHORT = dict(t_end=6.0, output_rate=50.0)
PHASE = dict(controller="phase", t_ramp=0.3)
# Two integrations of one ODE whose step sequences differ (other components in the error norm,
# other located events) each hold their local error to rtol = atol = 1e-10 per step; on the
# stable walking cycle errors do not grow from step to step, so after the ~1e4 steps of a 6 s
# run the two differ by at most ~1e4 * 1e-10 = 1e-6 (rad, rad/s, s, J).
SAME_ODE = 1e-6
# The driven extra cables' W+ integrates max(P, 0) with its kinks (docs/integrator.md): at the
# default tolerances its error was measured at 4e-7 of W+ on the top-cable case below, which
# falls with the tolerances (1.6e-7 at 1e-11, 2e-10 at 1e-12); allowed: 5 times that.
KINKED_W_POS = 2e-6


def _close_runs(a, b, tol=SAME_ODE):
    """Two runs of one ODE: the same touchdowns, at times and states within ``tol``, and the
    same samples within ``tol``; returns the largest difference seen."""
    ea, eb = a.raw.events, b.raw.events
    assert a.outcome == b.outcome and ea.shape == eb.shape
    assert np.array_equal(ea[:, K.EV_WHEEL], eb[:, K.EV_WHEEL])
    diffs = [np.abs(ea[:, K.EV_T] - eb[:, K.EV_T]).max(),
             np.abs(ea[:, K.EV_Y_AFTER_COLS][:, :K.N_MECH]
                    - eb[:, K.EV_Y_AFTER_COLS][:, :K.N_MECH]).max(),
             np.abs(a.raw.out_y[:, :K.N_MECH] - b.raw.out_y[:, :K.N_MECH]).max()]
    assert max(diffs) < tol, diffs
    return max(diffs)


@pytest.mark.parametrize("drive", [{}, PHASE, {**PHASE, "A_bottom": 0.005},
                                   {"controller": "sine", "f": 1.5, "A_front": 0.004}])
def test_a_zero_amplitude_is_the_passive_extra_cable_to_the_bit(drive):
    """A = 0 (whatever psi) drives nothing: the stroke is exactly +0, no work is carried, and the
    run is the passive extra cable's bit for bit."""
    base = sw.simulate(**SHORT, **drive, extra_cable=[HUB])
    zero = sw.simulate(**SHORT, **drive, extra_cable=[{**HUB, "A": 0.0, "psi": 1.3}])
    assert not zero.config.driven_extra_cables
    _same_raw(base, zero)
    assert zero.summary() == base.summary()
    assert not zero.timeseries["extra_stroke"].values.any()


@pytest.mark.numerics
@pytest.mark.parametrize("controller", ["sine", "phase"])
@pytest.mark.parametrize("law", ["linear", "tension_only"])
def test_energy_closes_with_a_driven_extra_cable(controller, law):
    """A driven extra cable's elastic energy 1/2 k (D - l - u)^2, damping loss and work
    -F du/dt enter the balance like the four's: it closes to 1e-8 of E(0) (the default
    tolerances' bound, docs/integrator.md), while the work it puts in is far larger than the
    residual (without W_net the balance would miss by it); W+ >= W_net (max(P, 0) >= P)."""
    traj = sw.simulate(t_end=10.0, output_rate=0, controller=controller, f=1.5, t_ramp=0.5,
                       extra_cable=[{**HUB, "A": 0.01, "psi": 1.0, "law": law}])
    s = traj.summary()
    balance = traj.energy_balance
    w_pos, w_net = traj.actuator_work
    assert s["n_steps_front"] > 10
    assert abs(balance["residual_rel"]) < 1e-8
    assert abs(w_net) > 1e4 * abs(balance["residual_J"])
    assert w_pos >= w_net and w_pos > 0
    assert s["actuator_work_J"] == w_pos


def test_a_driven_extra_cable_without_stiffness_or_damping_does_no_work():
    """With k = c = 0 the cable's force is exactly 0 whatever its stroke: its power -F du/dt is
    0, so W+ = W_net = 0 exactly, and the walker is the passive one to integrator tolerance
    (the run now carries the work quadratures, so its steps differ)."""
    base = sw.simulate(**SHORT, **PHASE)
    idle = sw.simulate(**SHORT, **PHASE,
                       extra_cable=[{**HUB, "k": 0.0, "c": 0.0, "A": 0.01, "psi": 1.0}])
    assert idle.config.driven and len(idle.raw.y_final) == K.NY + K.N_EXTRA_WORK
    assert idle.actuator_work == (0.0, 0.0)
    ts = idle.timeseries
    assert not ts["extra_tension"].values.any() and not ts["extra_power"].values.any()
    assert np.abs(ts["extra_stroke"].values).max() > 0.009  # the stroke does move
    _close_runs(base, idle)
    assert abs(idle.energy_balance["residual_rel"]) < 1e-8


@pytest.mark.parametrize("spine", [{}, {"cable": "tension_only", "alpha": 120, "kappa": 0.5}])
def test_a_driven_extra_cable_on_the_top_cable_ends_is_the_top_actuator(spine):
    """The top cable T_f - T_r driven by A_top, psi_top, and the same cable as an extra one
    front:T - rear:T with the top's k, c, law, natural length, A and psi while the top itself
    has k = c = 0 and no stroke: the same forces, so the same ODE. The trajectories and W_net
    agree to integrator tolerance (:data:`SAME_ODE`). W+ agrees to KINKED_W_POS of itself: the
    top's is summed between located sign changes of its power (exact to ~1e-10 here), the extra
    cable's integrated with its kinks, whose error the step-size control holds less tightly
    (4e-7 of W+ measured at the default tolerances, 2e-10 at 1e-12; docs/integrator.md)."""
    drive = {**PHASE, **spine, "A_bottom": 0.005}
    top = {"A": 0.004, "psi": 1.0}
    original = sw.simulate(**SHORT, **drive, A_top=top["A"], psi_top=top["psi"])
    law = original.config.spine.law(0)
    moved = sw.simulate(**SHORT, **drive, k_top=0.0, c_top=0.0, extra_cable=[{
        "from": "front:T", "to": "rear:T", "k": law.k, "c": law.c, "law": law.law,
        "natural_length": float(natural_lengths(original.config)[0]), **top}])
    assert moved.config.driven_extra_cables == (0,)
    _close_runs(original, moved)
    (p0, n0), (p1, n1) = original.actuator_work, moved.actuator_work
    assert p0 > 0.1 and abs(p1 - p0) < KINKED_W_POS * p0 and abs(n1 - n0) < SAME_ODE, (
        p0, p1, n0, n1)
    ts0, ts1 = original.timeseries, moved.timeseries
    assert np.abs(ts1["extra_stroke"].values[:, 0] - ts0["stroke"].values[:, 0]).max() < SAME_ODE
    # F = k (D - l - u) + c (dD/dt - du/dt): D and its rate move with the state by at most the
    # rod length L per unit of angle or rate, so the tensions differ by <= (k + c) L SAME_ODE.
    bound = (law.k + law.c) * original.config.walker.L * SAME_ODE
    assert np.abs(ts1["extra_tension"].values[:, 0] - ts0["tension"].values[:, 0]).max() < bound


@pytest.mark.numerics
def test_exact_jacobian_matches_differences_with_a_driven_extra_cable():
    """The phase controller's extra stroke follows theta_f, dtheta_f; the variational Jacobian
    (complex steps through the dynamics, strokes included) agrees with central differences
    within their own error bound (helpers.fd_jacobian_bound), and the drive changes the
    Jacobian from the same walker's with A = 0 by far more than that bound."""
    cable = {**HUB, "k": 200.0, "c": 2.0}
    passive = sw.make_config(controller="phase", t_end=20.0, extra_cable=[cable])
    c = assert_driven_cycle_jacobian_is_exact(
        passive.replace(extra_cable=[{**cable, "A": 0.01, "psi": 0.5}]), passive)
    assert c.config.driven_extra_cables == (0,)


def test_driven_extra_cables_from_toml_and_one_line_of_text(tmp_path):
    """A and psi in a [[spine.extra_cable]] table, in --set extra_cable=... (the explorer's field
    reads the same text) and back: TOML, the command line and the field's text give the same
    configuration."""
    from spinewalk.explore.form import text_of
    from spinewalk.explore.report import command_line, to_toml
    from spinewalk.model.params import extra_cables_from_text, flatten_params, parse_assignment

    path = tmp_path / "drive.toml"
    path.write_text('[actuation]\ncontroller = "phase"\n\n[[spine.extra_cable]]\n'
                    'from = "rear:H"\nto = "front:H"\nk = 300\nA = 0.01\npsi = 1.57\n')
    from_toml = sw.make_config(**sw.load_toml(path))
    name, value = parse_assignment("extra_cable=rear:H front:H k=300 A=0.01 psi=1.57")
    config = sw.make_config(controller="phase", **{name: value})
    assert config == from_toml
    (cable,) = config.spine.extra_cable
    assert (cable.A, cable.psi) == (0.01, 1.57) and config.driven_extra_cables == (0,)
    assert "extra_cable=rear:H front:H k=300.0 A=0.01 psi=1.57" in command_line(config)
    again = sw.make_config(**flatten_params(tomllib.loads(to_toml(config)), "x"))
    assert again == config
    field = text_of(config.spine.extra_cable)
    assert sw.make_config(controller="phase", extra_cable=extra_cables_from_text(field)) == config
    # A passive cable's records stay as they were: no A or psi written.
    assert "A=" not in command_line(sw.make_config(extra_cable=[HUB]))


@pytest.mark.parametrize("params, words", [
    ({"extra_cable": [{**HUB, "A": 0.01}]}, "'extra_cable[0].A' = 0.01: a driven extra cable "
                                             "needs a controller"),
    ({"controller": "phase", "extra_cable": [HUB, {**HUB, "A": 5.0}]},
     "'extra_cable[1].A' = 5: a stroke this large"),
    ({"controller": "phase", "extra_cable": [{**HUB, "natural_length": 0.2, "A": -0.2}]},
     "allowed: |A| < l_n = 0.2 m"),
    ({"controller": "phase", "extra_cable": [{**HUB, "psi": "x"}]}, "'psi'"),
    ({"controller": "phase", "extra_cable": [{**HUB, "A": math.inf}]}, "'A'"),
])
def test_bad_driven_extra_cables_get_one_clear_error(params, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        sw.make_config(**params)


def test_the_drawn_extra_cables_join_their_attachment_points():
    """draw_walker (the animation's frame and the --plot snapshot) draws one dashed line per
    extra cable, from the point s along one rod to the point s' along the other: hub
    (x_foot + R sin theta, z_foot + R cos theta) plus s (sin gamma, cos gamma), from the state."""
    import matplotlib.pyplot as plt

    from spinewalk.plots.animation import draw_walker

    traj = sw.simulate(t_end=1.0, output_rate=20.0, **PHASE, extra_cable=[
        {**HUB, "A": 0.01}, {"from": "rear:T", "to": "front:0.75", "law": "tension_only"}])
    ends = [("rear", 0.0, "front", 0.0), ("rear", traj.config.walker.L, "front", 0.75)]
    ts = traj.timeseries
    R = traj.config.walker.R
    for i in (0, 7, len(ts["time"]) - 1):
        fig, ax = plt.subplots()
        try:
            draw_walker(ax, traj, i)
            dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
            assert len(dashed) == len(ends)
            for line, (wheel_p, s_p, wheel_q, s_q) in zip(dashed, ends):
                expected = []
                for wheel, s in ((wheel_p, s_p), (wheel_q, s_q)):
                    h = ("rear", "front").index(wheel)
                    th, ga = ts["theta"].values[i, h], ts["gamma"].values[i, h]
                    hub = (ts["foot_x"].values[i, h] + R * math.sin(th),
                           ts["foot_z"].values[i, h] + R * math.cos(th))
                    expected.append((hub[0] + s * math.sin(ga), hub[1] + s * math.cos(ga)))
                np.testing.assert_allclose(line.get_xydata(), expected, rtol=0, atol=1e-12)
        finally:
            plt.close(fig)


def test_the_summary_table_lists_extra_tension_only_with_extra_cables():
    """`spinewalk simulate` prints extra_tension_max_N for a walker with extra cables and leaves
    the row out without them (its value is then None: there is no such tension); the JSON
    summary keeps the field either way (its schema is fixed)."""
    from typer.testing import CliRunner

    from spinewalk.cli import app

    plain = CliRunner().invoke(app, ["simulate", "--t-end", "0.5"], terminal_width=120)
    assert plain.exit_code == 0, plain.output
    assert "extra_tension_max_N" not in plain.stdout and "actuator_work_J" in plain.stdout
    line = "rear:H front:H k=300 A=0.01 psi=1.57"
    driven = CliRunner().invoke(app, ["simulate", "--t-end", "0.5", "--set", "controller=phase",
                                      "--set", f"extra_cable={line}"], terminal_width=120)
    assert driven.exit_code == 0, driven.output
    row = next(r for r in driven.stdout.splitlines() if "extra_tension_max_N" in r)
    assert float(row.split("\u2502")[2]) > 0  # the value column, between box rules
    as_json = CliRunner().invoke(app, ["simulate", "--t-end", "0.5", "--json"])
    assert json.loads(as_json.stdout)["extra_tension_max_N"] is None


def test_the_stepper_counts_a_driven_extra_cables_work_as_simulate_does():
    """control.Stepper (one front step a call, the environment's and the feedback laws' runner)
    walks the same run as simulate, so its W+ so far is simulate's W+ to the bit, the driven
    extra cable's W_x+ included (packing.actuator_work's rule, shared by both)."""
    from spinewalk.control.stepper import Stepper

    cfg = sw.make_config(controller="phase", t_ramp=1.0, t_end=6.0,
                         extra_cable=[{"from": "rear:H", "to": "front:H", "k": 200.0, "A": 0.01,
                                       "psi": 1.0}])
    whole = sw.simulate(cfg)
    st = Stepper(cfg)
    while not st.done:
        st.advance()
    assert whole.actuator_work[0] > 0.0
    assert st.work_pos == whole.actuator_work[0]
    assert st.trajectory().actuator_work == whole.actuator_work

"""Step-to-step feedback (spinewalk.control; docs/model.md, "Feedback controllers"): the zero-gain
law is the open-loop run to the bit, a target change keeps the strokes C1, the speed law's cycle
walks at its target speed with the stability the closed loop's multipliers predict, and the LQR
gain on the exact return-map Jacobian stabilises an open-loop-unstable gait."""

import numpy as np
import pytest

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.analysis.cycles import limit_cycle
from spinewalk.analysis.section import section_state
from spinewalk.control.laws import FeedbackLaw, run_feedback, speed_law
from spinewalk.control.linear import closed_loop, lqr_law
from spinewalk.model.packing import pack

LEVEL = sw.preset("level-walker", t_end=10.0)
# An open-loop-unstable gait: at k = 1000 N/m, phi = 0.05 the passive period-1 cycle is unstable
# (docs/gait.md); with two 1 mm strokes for the feedback to correct, Newton from the simulated
# guess finds a period-1 cycle with the multiplier 3.955 (docs/how-to/control.md). No ramp-in, so
# that a run from the section is the return map's.
UNSTABLE = sw.make_config(k=1000, phi=0.05, controller="phase", A_bottom=1e-3, A_top=1e-3,
                          t_ramp=0.0)


@pytest.mark.parametrize("law", [
    speed_law("A_bottom", 0.0, v_ref=0.9),
    FeedbackLaw(("A_top", "psi_rear"), np.zeros((2, 7)), np.zeros((2, 2)), np.zeros(2)),
], ids=["speed", "state"])
def test_a_zero_gain_law_is_the_open_loop_run_to_the_bit(law):
    """With every gain 0 the corrections stay 0 and the feedback path's strokes are the phase
    controller's: the same touchdowns, time series and final state, bit for bit."""
    plain = sw.simulate(LEVEL)
    fed = run_feedback(LEVEL, law)
    assert np.array_equal(fed.raw.events, plain.raw.events)
    assert np.array_equal(fed.raw.out_y, plain.raw.out_y)
    assert np.array_equal(fed.raw.y_final, plain.raw.y_final)
    assert fed.summary() == plain.summary()


def test_the_feedback_path_with_zero_corrections_is_the_phase_controllers_to_the_bit():
    """The kernel's feedback path (clock on, every correction 0) gives the phase controller's
    strokes, rates and torques bit for bit, at any state and time (ramp-in included): the run
    state's owner may leave the clock off while no correction is set."""
    for name in ("level-walker", "level-walker-hinge"):
        cfg = sw.preset(name)
        p = pack(cfg, sw.rest_state(cfg))
        on = p.data.copy()
        on[K.D_FB_CLOCK] = K.FB_PHASE
        rng = np.random.default_rng(8)
        for _ in range(200):
            y = np.zeros(K.NY)
            y[:K.N_MECH] = rng.uniform(-1, 1, K.N_MECH)
            t = rng.uniform(0, 0.6)
            a = K.actuators(t, y, p)
            b = K.actuators(t, y, K.Packed(p.model, on))
            assert np.array(a[0] + a[1] + a[2]).tobytes() == np.array(b[0] + b[1] + b[2]).tobytes()


def test_a_held_memory_is_the_blend_of_equal_ends_and_the_corrected_walker_to_the_bit():
    """Constant amplitude corrections (the same at both ends, no phase corrected) are held
    (memory_mode gives FB_HOLD, decided once per step): the held strokes, rates and torques are
    the blend's on the same memory (FB_PHASE) and the phase controller's of the walker whose
    amplitudes are the corrected ones, bit for bit, at any state and time (ramp-in included).
    A memory that moves or corrects a phase blends with the clock given; all zeros is off."""
    from spinewalk.control.stepper import CORRECTIONS

    rng = np.random.default_rng(11)
    for name in ("level-walker", "level-walker-hinge"):
        cfg = sw.preset(name)
        p = pack(cfg, sw.rest_state(cfg))
        driven = list(cfg.actuation.driven_actuators)
        nominal = np.array(cfg.actuation.amplitudes + cfg.actuation.torques)
        corr = np.zeros(K.N_FB)
        corr[driven] = rng.uniform(-0.3, 0.3, len(driven)) * np.abs(nominal[driven])
        data = p.data.copy()
        data[K.D_FB_FROM:K.D_FB_FROM + K.N_FB] = corr
        data[K.D_FB_TO:K.D_FB_TO + K.N_FB] = corr
        assert K.memory_mode(data, K.FB_PHASE) == K.FB_HOLD
        held, blended = data.copy(), data.copy()
        held[K.D_FB_CLOCK] = K.FB_HOLD
        blended[K.D_FB_CLOCK] = K.FB_PHASE
        corrected = cfg.replace(**{CORRECTIONS[j]: float(nominal[j] + corr[j]) for j in driven})
        plain = pack(corrected, sw.rest_state(corrected))
        for _ in range(200):
            y = np.zeros(K.NY)
            y[:K.N_MECH] = rng.uniform(-1, 1, K.N_MECH)
            t = rng.uniform(0, 0.6)
            outs = [K.actuators(t, y, q) for q in (K.Packed(p.model, held),
                                                    K.Packed(p.model, blended), plain)]
            a, b, c = (np.array(o[0] + o[1] + o[2]).tobytes() for o in outs)
            assert a == b == c
        moving = data.copy()
        moving[K.D_FB_TO + driven[0]] += 1e-4
        assert K.memory_mode(moving, K.FB_PHASE) == K.FB_PHASE
        assert K.memory_mode(moving, K.FB_TIME) == K.FB_TIME
        phase = data.copy()
        phase[K.D_FB_FROM + K.N_ACTUATORS + driven[0]] = 0.1
        phase[K.D_FB_TO + K.N_ACTUATORS + driven[0]] = 0.1
        assert K.memory_mode(phase, K.FB_PHASE) == K.FB_PHASE
        assert K.memory_mode(p.data, K.FB_PHASE) == K.FB_OFF


def test_a_new_target_keeps_every_stroke_and_its_rate_continuous_at_the_touchdown():
    """The stroke just before a front touchdown (gait phase s = 1, blending m0 -> m1) equals the
    one just after (s = 0, blending m1 -> m2), and so do their rates at the same dtheta_f: the
    blend's weight is 1 with zero slope at s = 1 and 0 with zero slope at s = 0."""
    cfg = sw.preset("level-walker", t_ramp=0.0)
    p = pack(cfg, sw.rest_state(cfg))
    w = cfg.walker
    rng = np.random.default_rng(3)
    m0, m1, m2 = (rng.uniform(-1e-3, 1e-3, K.N_FB) for _ in range(3))
    y = np.zeros(K.NY)
    y[K.DTH_F] = 1.7

    def actuators(theta_f, m_from, m_to):
        data = p.data.copy()
        data[K.D_FB_CLOCK] = K.FB_PHASE
        data[K.D_FB_FROM:K.D_FB_FROM + K.N_FB] = m_from
        data[K.D_FB_TO:K.D_FB_TO + K.N_FB] = m_to
        y[K.TH_F] = theta_f
        u, du, tau = K.actuators(5.0, y, K.Packed(p.model, data))
        return np.array(u + du + tau)

    before = actuators(w.phi + w.alpha0, m0, m1)
    after = actuators(w.phi - w.alpha0, m1, m2)
    # The strokes' clock sin(2 pi s + psi) is the same at s = 0 and 1 up to the rounding of 2 pi.
    assert np.allclose(before, after, rtol=0, atol=1e-15)
    # ... and the targets do change the strokes in between.
    middle = actuators(w.phi, m1, m2) - actuators(w.phi, m1, m1)
    assert np.abs(middle).max() > 1e-5


def test_the_speed_law_walks_at_its_target_speed_and_its_multipliers_predict_the_runs():
    """The speed law has integral action: at its cycle v_n = v_ref, so lambda / tau = v_ref to
    Newton's tolerance. With a gain of one sign the closed loop's multipliers are inside the unit
    circle and a 40 s run settles near v_ref; with the other sign one is outside and the run
    loses the gait."""
    cfg = sw.preset("level-walker")
    cycle = limit_cycle(cfg)
    lam = cfg.walker.step_length
    assert abs(lam / cycle.cycle_time_s - 0.6868) < 1e-3  # the preset's documented 0.687 m/s
    good = closed_loop(cfg, speed_law("A_bottom", 0.01, 0.70), cycle)
    bad = closed_loop(cfg, speed_law("A_bottom", -0.01, 0.70), cycle)
    for cl in (good, bad):
        assert lam / cl.tau_s == pytest.approx(0.70, abs=1e-8)
    assert good.spectral_radius < 1 < bad.spectral_radius
    assert good.open_loop_spectral_radius < 1  # the preset's own gait is stable
    settled = run_feedback(cfg, good.law, samples=False)
    assert settled.outcome is sw.Outcome.WALKING
    assert abs(settled.summary()["speed_mps"] - 0.70) < abs(0.6868 - 0.70) / 5
    lost = run_feedback(cfg, bad.law, samples=False)
    assert lost.outcome is not sw.Outcome.WALKING


def test_the_lqr_gain_stabilises_an_open_loop_unstable_gait():
    """Discrete LQR on the cycle's exact Jacobian: the largest multiplier is above 1 open loop and
    below 1 closed loop; simulated from the cycle's fixed point nudged by 1e-4 rad/s, the closed
    loop returns to the cycle while the open loop leaves it."""
    cycle = limit_cycle(UNSTABLE)
    law, lin = lqr_law(UNSTABLE, cycle, ["A_bottom", "A_top"])
    assert np.abs(np.linalg.eigvals(lin.A)).max() > 1.5
    cl = closed_loop(UNSTABLE, law, cycle)
    assert cl.open_loop_spectral_radius > 1.5
    assert cl.spectral_radius < 0.6
    np.testing.assert_allclose(cl.m, 0.0, atol=1e-9)  # the cycle needs no correction
    z = cycle.fixed_point.copy()
    z[5] += 1e-4
    start = section_state(z, cycle.gap_m, UNSTABLE)
    zero = FeedbackLaw(law.names, np.zeros_like(law.K), np.zeros_like(law.D), np.zeros(2))
    deviation = {}
    for name, each in (("lqr", law), ("open", zero)):
        traj = run_feedback(UNSTABLE, each, start, samples=False, max_front_steps=12)
        deviation[name] = np.abs(traj.poincare()[-1, :7] - cycle.fixed_point).max()
    assert deviation["lqr"] < 1e-5 < 1e-3 < deviation["open"]


def test_feedback_needs_the_phase_controller_and_driven_actuators():
    with pytest.raises(sw.ParameterError, match="controller = phase"):
        run_feedback(sw.make_config(), speed_law("A_bottom", 0.1, 0.5))
    with pytest.raises(sw.ParameterError, match="A_top"):
        run_feedback(sw.preset("level-walker-hinge"), speed_law("A_top", 0.1, 0.5))


# ---- the closed loop from the command line (spinewalk gait --feedback) -----------------------

UNSTABLE_SET = ["--set", "k=1000", "--set", "phi=0.05", "--set", "controller=phase",
                "--set", "A_bottom=0.001", "--set", "A_top=0.001", "--set", "t_ramp=0"]


def _gait(*args):
    from typer.testing import CliRunner

    from spinewalk.cli import app

    return CliRunner().invoke(app, ["gait", *args], env={"COLUMNS": "200"})  # tables unwrapped


@pytest.mark.numerics
def test_gait_feedback_lqr_is_control_closed_loop_and_stabilises_the_unstable_gait():
    """`spinewalk gait --feedback lqr` on the open-loop-unstable gait: the open loop's largest
    multiplier is above 1.5 and the closed loop's below 0.6, and every number of the closed loop
    (gain, fixed point, period, multipliers) is control.closed_loop's on lqr_law's law to 1e-12:
    the command runs the same computation on the same cycle."""
    import json

    result = _gait(*UNSTABLE_SET, "--feedback", "lqr", "--feedback-on", "A_bottom,A_top",
                   "--json")
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    cl_d = d["closed_loop"]
    assert d["spectral_radius"] > 1.5 and d["stable"] is False
    assert cl_d["spectral_radius"] < 0.6 and cl_d["stable"] is True
    assert cl_d["open_loop_spectral_radius"] > 1.5
    cycle = limit_cycle(UNSTABLE)
    law, _ = lqr_law(UNSTABLE, cycle, ["A_bottom", "A_top"], q=1.0, r=1.0)
    cl = closed_loop(UNSTABLE, law, cycle)
    assert d["spectral_radius"] == pytest.approx(cycle.spectral_radius, abs=1e-12)
    assert cl_d["corrections"] == ["A_bottom", "A_top"] and (cl_d["q"], cl_d["r"]) == (1.0, 1.0)
    np.testing.assert_allclose(cl_d["K"], law.K, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cl_d["D"], law.D, rtol=0, atol=1e-12)
    z = [cl_d["fixed_point"][c] for c in cl_d["K_columns"]]
    np.testing.assert_allclose(z, cl.z, rtol=0, atol=1e-12)
    np.testing.assert_allclose(list(cl_d["memory"].values()), cl.m, rtol=0, atol=1e-12)
    assert cl_d["step_period_s"] == pytest.approx(cl.tau_s, abs=1e-12)
    assert cl_d["speed_mps"] == pytest.approx(UNSTABLE.walker.step_length / cl.tau_s, abs=1e-12)
    mu = np.array([complex(*m) for m in cl_d["multipliers"]])
    assert len(mu) == 7 + 2 == len(cl_d["state"])
    np.testing.assert_allclose(mu, cl.multipliers, rtol=0, atol=1e-12)
    assert cl_d["spectral_radius"] == pytest.approx(cl.spectral_radius, abs=1e-12)
    mu_open = np.array([complex(*m) for m in cl_d["open_loop_multipliers"]])
    np.testing.assert_allclose(mu_open, cl.open_loop_multipliers, rtol=0, atol=1e-12)


@pytest.mark.numerics
def test_gait_feedback_plot_draws_the_closed_loops_multipliers_of_the_json(tmp_path, monkeypatch):
    """`spinewalk gait --feedback lqr --json --plot`: the figure's closed-loop points (the
    crosses, artist ``closed_loop``) are the --json output's closed-loop multipliers exactly
    (the same numbers drawn, not recomputed), its open-loop points (circles) the open loop's
    cycle's non-neutral multipliers, with the unit circle and a legend naming both loops."""
    import json

    from spinewalk.plots import figures

    drawn = []
    real = figures.multipliers_figure

    def keep(*args, **kwargs):
        drawn.append(real(*args, **kwargs))
        return drawn[-1]

    monkeypatch.setattr(figures, "multipliers_figure", keep)
    plot = tmp_path / "multipliers.png"
    result = _gait(*UNSTABLE_SET, "--feedback", "lqr", "--feedback-on", "A_bottom,A_top",
                   "--json", "--plot", str(plot))
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = drawn
    (ax,) = fig.axes
    lines = ax.get_lines()
    closed = [line for line in lines if line.get_gid() == "closed_loop"]
    assert len(closed) == 1 and closed[0].get_marker() == "x"
    points = np.column_stack([closed[0].get_xdata(), closed[0].get_ydata()])
    np.testing.assert_array_equal(points, np.array(d["closed_loop"]["multipliers"]))
    (open_loop,) = [line for line in lines if line.get_label() == "open loop"]
    assert open_loop.get_marker() == "o"
    neutral = np.array(d["neutral"])
    np.testing.assert_array_equal(np.column_stack([open_loop.get_xdata(), open_loop.get_ydata()]),
                                  np.array(d["multipliers"])[~neutral])
    (circle,) = [line for line in lines if line.get_label().startswith("unit circle")]
    np.testing.assert_allclose(np.hypot(circle.get_xdata(), circle.get_ydata()), 1.0, atol=1e-15)
    legend = [text.get_text() for text in ax.get_legend().get_texts()]
    assert {"open loop", "closed loop"} <= set(legend)
    # The unstable open loop lies outside the circle and the closed loop inside: both in view.
    assert max(np.abs(ax.get_xlim()).max(), np.abs(ax.get_ylim()).max()) >= np.abs(points).max()


@pytest.mark.numerics
def test_gait_feedback_speed_walks_at_v_ref_and_prints_both_loops_side_by_side():
    """`spinewalk gait --feedback speed` on the level walker: the closed loop's cycle walks at
    --v-ref to Newton's tolerance (the law's integral action), with one multiplier more than the
    open loop's 7 + 1 (the step period it reads), inside the unit circle for the gain's stable
    sign; the table shows both loops' multipliers and the law's gains."""
    import json

    result = _gait("--preset", "level-walker", "--feedback", "speed", "--feedback-on",
                   "A_bottom", "--gain", "0.01", "--v-ref", "0.70", "--json")
    assert result.exit_code == 0, result.output
    cl_d = json.loads(result.stdout)["closed_loop"]
    assert cl_d["speed_mps"] == pytest.approx(0.70, abs=1e-8)
    assert (cl_d["gain"], cl_d["v_ref"], cl_d["k_v"]) == (0.01, 0.70, [0.01])
    assert len(cl_d["multipliers"]) == 7 + 1 + 1
    assert cl_d["state"][-2:] == ["m_A_bottom", "step_period_s"]
    assert cl_d["stable"] is True and cl_d["spectral_radius"] < 1
    table = _gait("--preset", "level-walker", "--feedback", "speed", "--feedback-on",
                  "A_bottom", "--gain", "0.01", "--v-ref", "0.70")
    assert table.exit_code == 0, table.output
    largest = f"{cl_d['multiplier_moduli'][0]:.8f}"
    for text in ("closed loop", "open |mu|", "closed |mu|", "k_v", largest):
        assert text in table.stdout


@pytest.mark.parametrize("args, option", [
    (["--feedback", "pid"], "--feedback must be one of lqr, speed"),
    ([*UNSTABLE_SET, "--feedback", "lqr", "--feedback-on", "A_bottom,A_nope"], "--feedback-on"),
    ([*UNSTABLE_SET, "--feedback", "lqr", "--feedback-on", "A_bottom,A_rear"], "--feedback-on"),
    ([*UNSTABLE_SET, "--feedback", "lqr", "--feedback-on", "A_bottom,"], "--feedback-on"),
    (["--feedback", "lqr"], "--feedback lqr corrects the phase controller"),
    ([*UNSTABLE_SET, "--feedback", "lqr", "--q", "nan"], "--q"),
    ([*UNSTABLE_SET, "--feedback", "lqr", "--r", "-1"], "--r"),
    ([*UNSTABLE_SET, "--feedback", "speed", "--gain", "inf"], "--gain"),
    ([*UNSTABLE_SET, "--feedback", "speed", "--gain", "0.01", "--v-ref", "nan"], "--v-ref"),
    ([*UNSTABLE_SET, "--feedback", "speed"], "--gain"),
    ([*UNSTABLE_SET, "--feedback", "speed", "--gain", "0.01", "--q", "2"], "--q"),
    ([*UNSTABLE_SET, "--feedback", "lqr", "--period", "2"], "--period"),
    ([*UNSTABLE_SET, "--feedback-on", "A_bottom"], "--feedback-on needs --feedback"),
], ids=["kind", "unknown", "undriven", "empty", "controller", "q-nan", "r-negative", "gain-inf",
        "v-ref-nan", "gain-missing", "other-law", "period", "no-feedback"])
def test_gait_feedback_bad_input_is_one_error_naming_the_option(args, option):
    """Every option is checked before any work: one line on stderr naming the option, exit 2,
    no traceback."""
    result = _gait(*args)
    assert result.exit_code == 2, result.output
    assert option in result.stderr
    assert "Traceback" not in result.output and len(result.stderr.strip().splitlines()) == 1

"""Linearised spine modes about the rest shape and the resonance study (spinewalk.modes)."""

import math

import numpy as np
import pytest

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.analysis import modes
from spinewalk.model.geometry import cable_lengths


def cable_stiffness(config):
    """Independent K of the cables at the rest shape: k sum_i g_i g_i^T with g_i = dD_i/dq
    (no tension there, so no geometric-stiffness term), from geometry.cable_lengths."""
    start = sw.rest_state(config, rate=0.0)
    idx = [2, 3, 6, 7]
    h = 1e-6
    G = np.zeros((4, 4))
    for j, i in enumerate(idx):
        qp, qm = start.q.copy(), start.q.copy()
        qp[i] += h
        qm[i] -= h
        G[:, j] = (cable_lengths(sw.State(qp, start.qdot), config)
                   - cable_lengths(sw.State(qm, start.qdot), config)) / (2 * h)
    return config.spine.k * G.T @ G


@pytest.mark.numerics
def test_stiffness_matches_the_cable_formula():
    """K = -dQ/dq equals the independent k sum_i grad D_i grad D_i^T (no tension at rest: no geometric
    stiffness) to 1e-6 relative (both central differences, step 1e-6), is symmetric, and C = (c / k) K
    (Eq. 14: the damper acts on the same stretch as the spring)."""
    config = sw.make_config()
    m = modes.spine_modes(config)
    K = cable_stiffness(config)
    np.testing.assert_allclose(m.stiffness, K, rtol=1e-6, atol=1e-6 * np.abs(K).max())
    assert m.stiffness_asymmetry < 1e-8
    # The cables' damping is (c / k) times their stiffness.
    np.testing.assert_allclose(m.damping, config.spine.c / config.spine.k * K, rtol=1e-6,
                               atol=1e-6 * np.abs(K).max() * config.spine.c / config.spine.k)


@pytest.mark.numerics
def test_default_modes():
    """A rolling mode (both wheels together, no cable stretch) at 0 Hz, damping ratio (c / k) omega / 2,
    mass-orthonormal shapes (eigh's normalisation, 1e-10). The three elastic frequencies are regression
    pins from the code's own output at commit 1f38fb6, not independent facts."""
    m = modes.spine_modes()
    f = m.frequencies_hz
    assert f[0] == 0.0 and m.labels[0].startswith("rolling")
    # The rolling mode: both wheels turn together and the rods keep their angles.
    np.testing.assert_allclose(m.shape(0), [1, 0, 1, 0], atol=1e-6)
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6 (the elastic modes' frequencies).
    np.testing.assert_allclose(f[1:], [3.0422, 5.5495, 9.6942], atol=1e-3)
    assert m.elastic.tolist() == [False, True, True, True]
    # Stiffness-proportional damping: zeta = (c / k) omega / 2.
    w = 2 * math.pi * f[1:]
    np.testing.assert_allclose(m.damping_ratio[1:], 5 / 500 * w / 2, rtol=1e-6)
    # Mass-orthonormal shapes.
    np.testing.assert_allclose(m.shapes.T @ m.mass @ m.shapes, np.eye(4), atol=1e-10)


@pytest.mark.numerics
def test_spine_only_modes_are_sway_and_scissor():
    """Wheels held: the rest shape's mirror symmetry about the slope normal makes the modes symmetric
    (sway, [1, 1]) and antisymmetric (scissor, [-1, 1]), to 1e-8. The frequencies are regression pins
    from the code's own output at commit 1f38fb6."""
    m = modes.spine_modes(dofs="spine")
    assert m.dofs == ("gamma_r", "gamma_f")
    np.testing.assert_allclose(m.shape(0), [1, 1], atol=1e-8)
    np.testing.assert_allclose(m.shape(1), [-1, 1], atol=1e-8)
    assert m.labels == ["sway (rods turn together)", "scissor (the X opens and closes)"]
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6.
    np.testing.assert_allclose(m.frequencies_hz, [5.4936, 6.3530], atol=1e-3)


@pytest.mark.numerics
def test_frequencies_scale_with_root_stiffness():
    """Without gravity K is proportional to k and M does not depend on it, so each elastic frequency goes
    as sqrt(k): 4 k doubles it, to 1e-7 (rounding of the central-difference K)."""
    f1 = modes.spine_modes(k=500).frequencies_hz
    f4 = modes.spine_modes(k=2000).frequencies_hz
    np.testing.assert_allclose(f4[1:], 2 * f1[1:], rtol=1e-7)


@pytest.mark.numerics
def test_gravity_is_a_small_destabilising_correction():
    """Gravity's stiffness makes the rolling mode an inverted pendulum (omega^2 < 0, no frequency) and
    moves the elastic frequencies by under 2 % (docs/gait.md measures under 1 %)."""
    m0 = modes.spine_modes()
    mg = modes.spine_modes(gravity=True)
    assert np.isnan(mg.frequencies_hz[0]) and mg.omega2[0] < 0  # the inverted pendulums
    np.testing.assert_allclose(mg.frequencies_hz[1:], m0.frequencies_hz[1:], rtol=0.02)


def test_bad_dofs():
    """dofs other than "all" or "spine" is a ParameterError."""
    with pytest.raises(sw.ParameterError, match="dofs"):
        modes.spine_modes(dofs="wheels")


@pytest.mark.numerics
def test_resonance_study_small_grid():
    """The study's gaits are run_sweep's: the default point's speed (regression pin from the code's own
    output at commit 1f38fb6, reproduced by bench/scipy_reference.py), its ratio f_mode x step period
    (1e-8, the definition); the report covers the 4 walking points and 5 modes."""
    study = modes.resonance_study([140.0, 150.0], [0.7, 0.8], workers=1)
    assert study.attrs["gait_source"] == "spinewalk.studies.sweep.run_sweep"
    assert study["ratio"].shape == (2, 2, 3)
    s = study.sel(alpha=150.0, kappa=0.8)
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6 (the default speed and step
    # period), which the independent bench/scipy_reference.py reproduces to 1e-12 (docs/model.md).
    assert float(s["speed_mps"]) == pytest.approx(0.9087479276, abs=1e-8)
    f1 = modes.spine_modes(alpha=150.0, kappa=0.8).frequencies_hz[1]
    assert float(s["ratio"].sel(mode=1)) == pytest.approx(f1 * 0.42111065208, rel=1e-8)
    report = modes.resonance_report(study)
    assert report["n_walking"] == 4
    assert set(report["modes"]) == {"mode_1", "mode_2", "mode_3", "spine_1", "spine_2"}
    assert report["fastest"]["speed_mps"] == pytest.approx(float(study["speed_mps"].max()))


@pytest.mark.numerics
def test_cli_modes_json():
    """``modes --json``: step frequency = 1 / the default step period 0.42111065208 s (a regression pin
    from the code's own output), ratio = f_mode / f_step by definition; bad dofs exit 2; the grid form
    reports its 2 walking points."""
    import json

    from typer.testing import CliRunner

    from spinewalk.cli import app

    result = CliRunner().invoke(app, ["modes", "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d["frequencies_hz"][0] == 0.0
    assert d["step_frequency_hz"] == pytest.approx(1 / 0.42111065208, rel=1e-8)
    assert d["frequency_ratios"][1] == pytest.approx(d["frequencies_hz"][1]
                                                     / d["step_frequency_hz"])
    result = CliRunner().invoke(app, ["modes", "--dofs", "nope"])
    assert result.exit_code == 2
    result = CliRunner().invoke(app, ["modes", "--grid", "alpha=140:150:10", "--grid",
                                      "kappa=0.8", "--workers", "1", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["n_walking"] == 2


def test_modes_figures(tmp_path):
    """modes_figure titles the lowest elastic mode "1.28 x step" (3.0422 / 2.3747 Hz, docs/gait.md's
    table); resonance_figure has three panels and a colour bar, written at 13 x 4 in, 130 dpi."""
    from spinewalk.plots import figures

    m = modes.spine_modes()
    fig = figures.modes_figure(m, 2.3747)
    assert len(fig.axes) == 4 and "1.28 x step" in fig.axes[1].get_title()
    study = modes.resonance_study([150.0], [0.7, 0.8], workers=1)
    path = tmp_path / "res.png"
    fig = figures.resonance_figure(study, path)
    assert len(fig.axes) == 4  # three panels and the kappa colour bar
    assert_png(path, png_size((13, 4), 130))

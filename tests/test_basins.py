"""Basins of attraction over start states (spinewalk.basins)."""

import json

import numpy as np
import pytest

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.analysis import basins, gait


def test_start_state_axes():
    """Each basin axis sets its own coordinate of the paper's start (Eq. 22) and nothing else;
    ``spread`` opens the X by s/2 on each rod. An unknown axis, and a leg outside the stance range
    phi +- pi/N (docs/model.md, Start state), are refused."""
    config = sw.make_config()
    rest = sw.rest_state(config)
    s = basins.start_state(config, {"dtheta_r": 1.5, "spread": 10.0})
    assert s.qdot[2] == 1.5 and s.qdot[6] == rest.qdot[6]
    assert s.q[3] - rest.q[3] == pytest.approx(np.radians(5.0))
    assert s.q[7] - rest.q[7] == pytest.approx(-np.radians(5.0))
    with pytest.raises(sw.ParameterError, match="unknown basin axis"):
        basins.start_state(config, {"omega": 1.0})
    with pytest.raises(sw.ParameterError, match="stance range"):
        basins.start_state(config, {"theta_f": 1.0})


@pytest.mark.numerics
def test_default_walker_has_one_attractor_over_initial_rates():
    """Every start with wheel rates in [1, 4]^2 rad/s reaches the one cycle Newton finds (docs/gait.md,
    Basins): the same conserved foot gap (1e-9, rounding), orbit to 1e-4 (a class settles at PERIOD_TOL
    1e-5, within 1e-5 / (1 - 0.62) of the fixed point) and speed to 1e-6 (30 s is ~70 steps)."""
    b = basins.basin(x=("dtheta_r", [1.0, 2.5, 4.0]), y=("dtheta_f", [1.0, 2.5, 4.0]), t_end=30)
    assert len(b.classes) == 1 and b.classes[0].kind == "cycle"
    assert b.fractions() == {b.classes[0].name: 1.0}
    cycle = gait.limit_cycle()
    c = b.classes[0]
    assert c.period == 1 and c.gap_m == pytest.approx(cycle.gap_m, abs=1e-9)
    np.testing.assert_allclose(c.orbit[-1], cycle.fixed_point, atol=1e-4)
    assert c.speed_mps == pytest.approx(cycle.speed_mps, abs=1e-6)


def test_failures_are_classes():
    """A failing start is a class named by its outcome, next to the cycle: the X turned 30 deg off its
    rest shape (spread = -30) collapses, while the paper's start (spread 0) walks."""
    b = basins.basin(x=("spread", [-30.0, 0.0]), y=("dtheta_f", [2.0]), t_end=20)
    kinds = [b.classes[k].kind for k in b.labels[0]]
    assert kinds == ["collapsed", "cycle"]


@pytest.mark.numerics
def test_two_coexisting_gaits():
    """k = 1000 N/m, phi = 0.056: two stable period-1 gaits with the same foot gap."""
    params = dict(k=1000, phi=0.056)
    b = basins.basin(params, x=("dgamma_r", [0.0, 1.0]), y=("dgamma_f", [-3.0]), workers=2)
    assert [b.classes[k].kind for k in b.labels[0]] == ["cycle", "cycle"]
    assert len(b.classes) == 2
    speeds = sorted(c.speed_mps for c in b.classes)
    assert speeds == pytest.approx([0.3841, 0.4839], abs=1e-3)
    for c in b.classes:
        cycle = gait.limit_cycle(params, guess=(c.orbit[-1], c.gap_m))
        assert cycle.stable
        np.testing.assert_allclose(cycle.fixed_point, c.orbit[-1], atol=1e-4)


def test_bad_axes():
    """The two axes must differ and be known (basins.AXES); otherwise one ParameterError."""
    with pytest.raises(sw.ParameterError, match="differ"):
        basins.basin(x=("dtheta_r", [1.0]), y=("dtheta_r", [2.0]))
    with pytest.raises(sw.ParameterError, match="unknown basin axis"):
        basins.basin(x=("speed", [1.0]), y=("dtheta_r", [2.0]))


def test_cli_basin(tmp_path):
    """``spinewalk basin`` gives the 2 x 2 labels with the collapsed and cycle classes (as in
    test_failures_are_classes), a PNG of basin_figure's 7 x 5 in at 130 dpi, and exit code 2 for an axis
    without values."""
    from typer.testing import CliRunner

    from spinewalk.cli import app

    plot = tmp_path / "basin.png"
    result = CliRunner().invoke(app, ["basin", "--x", "dtheta_r=1,3", "--y", "spread=-30,0",
                                      "--t-end", "20", "--plot", str(plot), "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert np.array(d["labels"]).shape == (2, 2)
    assert {c["kind"] for c in d["classes"]} == {"collapsed", "cycle"}
    assert_png(plot, png_size((7, 5), 130))  # basin_figure's size and dpi
    result = CliRunner().invoke(app, ["basin", "--x", "dtheta_r"])
    assert result.exit_code == 2


@pytest.mark.numerics
def test_attractors_differ_by_their_foot_gap():
    """m_l = 0.72 kg: slow starts keep the rest shape's gap + 1 step (0.71 m/s), the paper's
    start reaches the gap of the rest shape itself (1.01 m/s): two attractors, told apart by
    the gap."""
    b = basins.basin(dict(m_l=0.72), x=("dtheta_r", [0.5, 2.0]), y=("dtheta_f", [0.5, 2.0]))
    slow, fast = b.classes[b.labels[0, 0]], b.classes[b.labels[1, 1]]
    assert slow.kind == fast.kind == "cycle" and slow is not fast
    steps = [gait.gap_in_steps(c.gap_m, b.config) for c in (slow, fast)]
    assert steps == pytest.approx([1.0, 0.0], abs=1e-9)
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6 (the speeds of the two cycles).
    assert slow.speed_mps == pytest.approx(0.713, abs=2e-3)
    assert fast.speed_mps == pytest.approx(1.006, abs=2e-3)

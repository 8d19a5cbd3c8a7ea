"""The figures of one run draw the data they are given, say what the run was, and refuse a run
with nothing to draw."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

import spinewalk as sw
from spinewalk.model.params import ParameterError
from spinewalk.plots import trajectory as T


@pytest.fixture(scope="module")
def traj():
    return sw.simulate(t_end=5)


@pytest.fixture(scope="module")
def collapsed():
    # alpha = 175 deg: the X is nearly flat and collapses at once (~0.1 s).
    run = sw.simulate(alpha=175, t_end=2)
    assert str(run.outcome) == "collapsed"
    return run


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_tension_panel_plots_the_last_three_seconds_and_marks_zero(traj):
    """The four tensions of the time series, and the zero line said to be 'pushing' below for
    linear cables (which push when compressed, docs/model.md); the legend beside the axes."""
    fig = T.tensions(traj, seconds=3.0)
    ax = fig.axes[0]
    lines = ax.get_lines()
    assert len(lines) == 5
    ts = traj.timeseries.sel(time=slice(2.0, None))
    for line, cable in zip(lines, ["top", "front_side", "bottom", "rear_side"]):
        np.testing.assert_array_equal(line.get_xdata(), ts["time"].values)
        np.testing.assert_array_equal(line.get_ydata(), ts["tension"].sel(cable=cable).values)
    zero = lines[4]
    assert set(np.asarray(zero.get_ydata())) == {0.0}
    assert "negative = pushing" in zero.get_label()
    assert (ts["tension"].values < 0).any()  # the default cables do push here: the note matters
    assert ax.get_ylabel() == "tension [N]" and ax.get_xlabel() == "time [s]"
    fig.canvas.draw()
    assert not _overlaps(ax.get_legend().get_window_extent(), ax.get_window_extent())
    plt.close(fig)
    slack = T.tensions(sw.simulate(t_end=1, cable="tension_only"), seconds=1.0)
    assert "slack" in slack.axes[0].get_lines()[4].get_label()
    plt.close(slack)


def test_angles_on_their_own_scales(traj):
    """theta_f on the left axis, gamma_f on a twin axis with its own range, both in rad."""
    fig = T.angles(traj)
    left, right = fig.axes
    ts = traj.timeseries.sel(time=slice(2.0, None))
    np.testing.assert_array_equal(left.get_lines()[0].get_ydata(),
                                  ts["theta"].sel(wheel="front").values)
    np.testing.assert_array_equal(right.get_lines()[0].get_ydata(),
                                  ts["gamma"].sel(wheel="front").values)
    assert left.get_ylabel().endswith("[rad]") and right.get_ylabel().endswith("[rad]")
    gamma = ts["gamma"].sel(wheel="front").values
    lo, hi = right.get_ylim()
    # gamma_f's own scale: its swing fills most of the right axis (on theta's it was a sliver).
    assert (gamma.max() - gamma.min()) / (hi - lo) > 0.8
    plt.close(fig)


def test_phase_planes_are_separate_panels_with_units(traj):
    """theta_f and gamma_f each in a phase plane of its own, angle [rad] against rate [rad/s];
    a walking run is titled as a steady state."""
    fig = T.phase_plane(traj, seconds=1.0)
    wheel, body = fig.axes
    part = traj.timeseries.sel(time=slice(4.0, None))
    for ax, angle in ((wheel, "theta"), (body, "gamma")):
        line = ax.get_lines()[0]
        np.testing.assert_array_equal(line.get_xdata(), part[angle].sel(wheel="front").values)
        np.testing.assert_array_equal(line.get_ydata(),
                                      part["d" + angle].sel(wheel="front").values)
        assert ax.get_xlabel().endswith("[rad]") and ax.get_ylabel().endswith("[rad/s]")
        assert "steady-state" in ax.get_title()
    plt.close(fig)


def test_a_collapsed_run_is_titled_by_its_collapse(collapsed):
    """A run that collapsed is no steady state: its phase planes say 'up to collapse at t'."""
    fig = T.phase_plane(collapsed)
    want = f"phase plane up to collapse at t = {collapsed.t_final:.3g} s"
    for ax in fig.axes:
        assert want in ax.get_title() and "steady" not in ax.get_title()
    plt.close(fig)


def test_a_run_without_time_series_is_refused():
    """output_rate = 0 keeps no time series: every one-run figure refuses it (no empty axes)."""
    run = sw.simulate(t_end=0.5, output_rate=0)
    for draw in (T.phase_plane, T.tensions, T.angles, T.trajectory_figure):
        with pytest.raises(ParameterError, match="output_rate"):
            draw(run)


def test_trajectory_figure_file(tmp_path, traj):
    """The PNG is 13 x 7 in at 130 dpi with the two phase planes, tensions, angles (+ twin)."""
    path = tmp_path / "fig.png"
    fig = T.trajectory_figure(traj)
    assert len(fig.axes) == 5
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert all("[" in label and "]" in label for label in labels), labels
    T.trajectory_figure(traj, path)
    with Image.open(path) as im:
        assert im.size == (13 * 130, 7 * 130)


def test_axis_labels_carry_the_parameters_units():
    """Units come from the parameters' own descriptions (docs/model.md): alpha in deg, k in N/m,
    phi in rad; kappa and the mass ratio are dimensionless; every section coordinate of the
    bifurcation diagram has its unit (angles rad, rates rad/s)."""
    from spinewalk.analysis.gait import SECTION_COORDS
    from spinewalk.plots import figures, style

    assert style.param_label("alpha") == r"$\alpha$ [deg]"
    assert style.param_label("k") == "k [N/m]"
    assert style.param_label("phi") == r"$\phi$ [rad]"
    assert style.param_label("kappa").endswith("[-]")
    assert style.param_label("mass_ratio").endswith("[-]")
    assert style.param_label("speed_mps", "m/s") == "walking speed [m/s]"
    assert set(figures.SECTION_UNITS) == set(SECTION_COORDS)
    for name, unit in figures.SECTION_UNITS.items():
        assert unit == ("rad/s" if name.startswith("d") else "rad")

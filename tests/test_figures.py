"""Figures draw the data they are given."""

import numpy as np
import pytest

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.plots import figures


@pytest.fixture(scope="module")
def traj():
    return sw.simulate(t_end=5)


def test_tension_panel_plots_the_last_three_seconds(traj):
    fig = figures.tensions(traj, seconds=3.0)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 4
    ts = traj.timeseries.sel(time=slice(2.0, None))
    for line, cable in zip(lines, ["top", "front_side", "bottom", "rear_side"]):
        np.testing.assert_array_equal(line.get_xdata(), ts["time"].values)
        np.testing.assert_array_equal(line.get_ydata(), ts["tension"].sel(cable=cable).values)


def test_angle_and_phase_panels(traj):
    fig = figures.angles(traj)
    theta = fig.axes[0].get_lines()[0]
    ts = traj.timeseries.sel(time=slice(2.0, None))
    np.testing.assert_array_equal(theta.get_ydata(), ts["theta"].sel(wheel="front").values)
    fig = figures.phase_plane(traj, seconds=1.0)
    wheel = fig.axes[0].get_lines()[0]
    part = traj.timeseries.sel(time=slice(4.0, None))
    np.testing.assert_array_equal(wheel.get_xdata(), part["theta"].sel(wheel="front").values)
    np.testing.assert_array_equal(wheel.get_ydata(), part["dtheta"].sel(wheel="front").values)


def test_trajectory_figure_file(tmp_path, traj):
    """The file is the three-panel figure (phase plane, tensions, angles) at 11 x 6.5 in, 130 dpi,
    its panels holding the run's lines."""
    path = tmp_path / "fig.png"
    fig = figures.trajectory_figure(traj, path)
    assert len(fig.axes) == 3
    assert [len(ax.get_lines()) >= n for ax, n in zip(fig.axes, (1, 4, 2))] == [True] * 3
    assert_png(path, png_size((11, 6.5), 130), min_ink=0.05)

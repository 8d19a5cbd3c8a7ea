"""The spinewalk command line: summary, JSON, files."""

import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.cli import app
from spinewalk.plots import figures
from spinewalk.simulate import UNITS


def test_json_is_one_object_with_the_summary():
    result = CliRunner().invoke(app, ["simulate", "--t-end", "6", "--json", "--alpha", "140"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    summary = json.loads(lines[0])
    assert summary["outcome"] == "walking"
    assert summary["t_end_s"] == 6.0
    assert summary["speed_mps"] > 0.5
    assert summary["lift_off_time_s"] is None


@pytest.mark.slow
def test_table_netcdf_csv_and_plot(tmp_path, monkeypatch):
    """The files hold the run asked for: the netCDF file every time-series variable with its unit,
    the run's parameters and its events (the same as simulate() gives in-process); the PNG the
    three-panel trajectory figure; the CSV one row per sample."""
    drawn = []

    def spy(traj, path=None, seconds=3.0):
        fig = trajectory_figure(traj, path, seconds)
        drawn.append(fig)
        return fig

    trajectory_figure = figures.trajectory_figure
    monkeypatch.setattr(figures, "trajectory_figure", spy)
    nc = tmp_path / "run.nc"
    png = tmp_path / "run.png"
    result = CliRunner().invoke(app, ["simulate", "--t-end", "5", "--out", str(nc), "--plot",
                                      str(png), "--set", "k=800"])
    assert result.exit_code == 0, result.output
    assert "speed_mps" in result.output and "walking" in result.output
    ds = xr.open_dataset(nc)
    assert ds.attrs["k"] == 800.0
    assert ds.sizes["time"] == 1001
    assert set(ds.data_vars) == set(UNITS) - {"time"}
    for name, var in ds.variables.items():
        if name in UNITS:
            assert var.attrs["units"] == UNITS[name], name
    assert list(ds["cable"].values) == ["top", "front_side", "bottom", "rear_side"]
    same = sw.simulate(t_end=5, k=800)
    np.testing.assert_array_equal(ds["theta"].values, same.timeseries["theta"].values)
    events = xr.open_dataset(nc, group="events")
    assert events.sizes["event"] > 20
    assert events["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(events["time"].values, same.events["time"].values)
    assert len(drawn) == 1 and len(drawn[0].axes) == 5  # two phase planes, tensions, angles + twin
    assert_png(png, png_size((13, 7), 130), min_ink=0.05)
    csv = tmp_path / "run.csv"
    assert CliRunner().invoke(app, ["simulate", "--t-end", "1", "--out", str(csv)]).exit_code == 0
    table = np.genfromtxt(csv, delimiter=",", names=True)
    assert table.shape == (201,)
    assert "tension_top_N" in table.dtype.names

"""The spinewalk command line: summary, JSON, files."""

import json

import numpy as np
import xarray as xr
from typer.testing import CliRunner

from spinewalk.cli import app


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


def test_table_netcdf_csv_and_plot(tmp_path):
    nc = tmp_path / "run.nc"
    png = tmp_path / "run.png"
    result = CliRunner().invoke(app, ["simulate", "--t-end", "5", "--out", str(nc), "--plot",
                                      str(png), "--set", "k=800"])
    assert result.exit_code == 0, result.output
    assert "speed_mps" in result.output and "walking" in result.output
    ds = xr.open_dataset(nc)
    assert ds.attrs["k"] == 800.0
    assert ds.sizes["time"] == 1001
    events = xr.open_dataset(nc, group="events")
    assert events.sizes["event"] > 20
    assert png.stat().st_size > 10_000
    csv = tmp_path / "run.csv"
    assert CliRunner().invoke(app, ["simulate", "--t-end", "1", "--out", str(csv)]).exit_code == 0
    table = np.genfromtxt(csv, delimiter=",", names=True)
    assert table.shape == (201,)
    assert "tension_top_N" in table.dtype.names

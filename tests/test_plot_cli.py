"""``spinewalk animate``, ``sweep --plot`` and ``simulate --plot``: what they write, and the bad
requests they refuse (exit code 2) before any simulation."""

import importlib

import pytest
from PIL import Image
from typer.testing import CliRunner

from spinewalk.cli import app


def _text(result) -> str:
    return " ".join(result.output.split())  # rich wraps long lines


@pytest.fixture
def no_work(monkeypatch):
    """Make any simulation or sweep fail the test: the refusals must come before the work."""
    def boom(*args, **kwargs):
        raise AssertionError("the command started computing before refusing the request")

    monkeypatch.setattr(importlib.import_module("spinewalk.simulate"), "simulate", boom)
    monkeypatch.setattr(importlib.import_module("spinewalk.studies.sweep"), "run_sweep", boom)


def test_animate_writes_the_window_at_the_pace(tmp_path):
    """--start 1 --stop 1.5 at 10 fps, real time: 0.5 s x 10 fps + 1 = 6 frames of 100 ms."""
    path = tmp_path / "walker.gif"
    result = CliRunner().invoke(app, ["animate", str(path), "--t-end", "2", "--start", "1",
                                      "--stop", "1.5", "--fps", "10", "--dpi", "30"])
    assert result.exit_code == 0, result.output
    assert "6 frames at 10 fps" in _text(result)
    with Image.open(path) as im:
        assert im.n_frames == 6 and im.info["duration"] == 100


@pytest.mark.parametrize("args, message", [
    (["w.avi"], ".gif or .mp4"),
    (["w.gif", "--set", "output_rate=0"], "output_rate = 0"),
    (["w.gif", "--fps", "0"], "--fps"),
    (["w.gif", "--t-end", "2", "--start", "3"], "--start"),
    (["w.gif", "--start", "2", "--stop", "1"], "--stop"),
    (["w.gif", "--fps", "30", "--duration", "10", "--start", "1", "--stop", "2"],
     "output_rate=300"),
    (["w.gif", "--set", "k=-1"], "k"),
])
def test_animate_refuses_bad_requests_before_simulating(tmp_path, no_work, args, message):
    """Each bad ``animate`` request (suffix, no time series, fps, window, a pace needing a finer series,
    a bad parameter) exits 2 naming the problem, before any simulation, and writes nothing."""
    args = [str(tmp_path / args[0]), *args[1:]]
    result = CliRunner().invoke(app, ["animate", *args])
    assert result.exit_code == 2, result.output
    assert message in _text(result)
    assert not list(tmp_path.iterdir())


def test_sweep_plot_needs_two_varying_axes(tmp_path, no_work):
    """--plot of a sweep with one varying axis (or a bad suffix) is refused before computing."""
    png = tmp_path / "map.png"
    result = CliRunner().invoke(app, ["sweep", "--grid", "alpha=140,150", "--grid", "kappa=0.8",
                                      "--plot", str(png), "--workers", "1", "--no-progress"])
    assert result.exit_code == 2, result.output
    assert "exactly 2 axes" in _text(result)
    result = CliRunner().invoke(app, ["sweep", "--grid", "alpha=140,150", "--grid",
                                      "kappa=0.6,0.8", "--plot", str(tmp_path / "map.gif")])
    assert result.exit_code == 2 and ".png, .pdf or .svg" in _text(result)
    assert not list(tmp_path.iterdir())


def test_sweep_plot_writes_the_map(tmp_path):
    """A 2 x 2 sweep with a fixed third axis: the map is written (13 x 7 in at 120 dpi)."""
    png = tmp_path / "map.png"
    result = CliRunner().invoke(app, ["sweep", "--grid", "alpha=150,175", "--grid",
                                      "kappa=0.6,0.8", "--grid", "k=500", "--set", "t_end=2",
                                      "--plot", str(png), "--workers", "1", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert f"written: {png}" in result.output.replace("\n", "")  # a path is cut, not spaced
    with Image.open(png) as im:
        assert im.size == (13 * 120, 7 * 120)


def test_simulate_plot_without_time_series_is_refused(tmp_path, no_work):
    """``simulate --plot`` with output_rate = 0 (no time series to draw) exits 2 before simulating
    and writes no file."""
    png = tmp_path / "run.png"
    result = CliRunner().invoke(app, ["simulate", "--set", "output_rate=0", "--plot", str(png)])
    assert result.exit_code == 2, result.output
    assert "output_rate = 0" in _text(result)
    assert not png.exists()

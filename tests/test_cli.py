"""The spinewalk command line: summary, JSON, files, help, the inputs a run echoes, notes."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.cli import app
from spinewalk.model.params import FIELDS, Config
from spinewalk.plots import figures
from spinewalk.simulate import UNITS


def test_json_is_one_object_with_the_summary():
    """``simulate --json`` writes exactly one JSON line, the run's summary: alpha = 140 walks the 6 s
    asked without lift-off. speed > 0.5 m/s is a sanity bound only (the default walks at 0.91 m/s,
    docs/gait.md), not a derived value."""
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


# ---- help, version, completion ------------------------------------------------------------------

COMMANDS = ["simulate", "sweep", "reproduce", "gait", "continue", "basin", "modes", "params"]


@pytest.mark.parametrize("command", COMMANDS)
def test_short_help_option_and_rendered_help(command):
    """-h is --help everywhere; every option is listed in the rendered text."""
    long = CliRunner().invoke(app, [command, "--help"])
    short = CliRunner().invoke(app, [command, "-h"])
    assert long.exit_code == 0 and short.exit_code == 0, short.output
    assert short.stdout == long.stdout
    command_obj = next(c for c in _click_commands() if c.name == command)
    for param in command_obj.params:
        for opt in param.opts:
            if opt.startswith("--"):
                assert opt in long.stdout, (command, opt)


def _click_commands():
    import typer.main

    group = typer.main.get_command(app)
    with group.make_context("spinewalk", ["--help"], resilient_parsing=True) as ctx:
        return [group.get_command(ctx, name) for name in group.list_commands(ctx)]


def test_root_help_lists_each_command_with_its_own_summary():
    """The root's command list is written from a table (spinewalk.cli.COMMANDS, so that
    ``spinewalk --help`` imports no command module): it must be, line for line, what click
    writes from the commands themselves."""
    import typer.main
    from typer.core import TyperGroup

    lazy = typer.main.get_command(app)
    eager = TyperGroup(name="spinewalk", commands={c.name: c for c in _click_commands()})
    texts = []
    for group in (lazy, eager):
        with group.make_context("spinewalk", ["--help"], resilient_parsing=True) as ctx:
            formatter = ctx.make_formatter()
            group.format_commands(ctx, formatter)
            texts.append(formatter.getvalue())
    assert texts[0] == texts[1]
    assert len(_click_commands()) == 15


def test_root_help_imports_neither_the_model_nor_numpy():
    """``spinewalk --help`` loads only the CLI's own modules (its start-up budget, 0.4 s, has no
    room for pydantic and numpy, about 0.15 s together), yet prints every command."""
    code = ("import sys, contextlib, io\n"
            "from spinewalk.cli import app\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):\n"
            "    app(['--help'])\n"
            "assert 'optimize' in out.getvalue()\n"
            "print(sorted(m for m in ('numpy', 'pydantic', 'numba', 'spinewalk.model.params')\n"
            "             if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("command, texts", [
    # units in brackets used to be read as rich markup tags and dropped
    ("simulate", ["[deg]", "[s]", "default 150", "default 40", "default 0.8"]),
    ("gait", ["[deg]", "[s]", "default: 1"]),
    ("basin", ["[deg]", "[rad/s]", "[s]", "default: dtheta_r=0.5:4:0.25"]),
    ("continue", ["[deg]", "default: 0.02", "default: 0.1", "default: 200"]),
    ("modes", ["[deg]", "default: all"]),
    ("sweep", ["[grid]", "[walker]"]),  # escaped by hand before: a guard that they stay
])
def test_help_shows_units_and_defaults(command, texts):
    """Each command's help shows its units in brackets and its defaults (rich used to read "[deg]" as a
    markup tag and drop it)."""
    result = CliRunner().invoke(app, [command, "--help"])
    assert result.exit_code == 0
    flowing = " ".join(result.stdout.split())  # help is wrapped to the terminal
    for text in texts:
        assert text in flowing, (command, text)


def test_version_alone_and_root_short_help():
    """``--version`` prints only "spinewalk <version>"; the root ``-h`` lists every command, each with
    its whole one-line summary (click cuts a summary at its first ". ")."""
    from spinewalk import __version__

    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"spinewalk {__version__}"
    root = CliRunner().invoke(app, ["-h"])
    assert root.exit_code == 0
    for command in COMMANDS:
        assert command in root.stdout
    # every command's one-line summary is a whole phrase (click cuts it at the first ". ")
    assert "Regenerate the paper's Fig. 4-8" in root.stdout


def test_shell_completion_is_offered(monkeypatch):
    """typer's completion options exist; the bash script calls back into the program. Where the
    shell cannot be detected (no shell among the parent processes, as under CI or ``nohup``),
    ``--show-completion`` takes the shell's name instead; the shell is named here, so that the
    test does not depend on how it was started."""
    import typer.completion

    root = CliRunner().invoke(app, ["--help"])
    assert "--install-completion" in root.stdout and "--show-completion" in root.stdout
    monkeypatch.setattr(typer.completion, "_get_shell_name", lambda: "bash")
    script = CliRunner().invoke(app, ["--show-completion"])
    assert script.exit_code == 0 and "COMPREPLY" in script.stdout
    assert "_SPINEWALK_COMPLETE" in script.stdout or "_ROOT_COMPLETE" in script.stdout


# ---- runs echo their inputs ---------------------------------------------------------------------


def test_json_echoes_every_parameter_used():
    """--json carries every parameter by its model name; the ones given are the values given,
    derived ones resolved (l_c = L/2, I_l = m_l L^2/12 for the uniform rod)."""
    result = CliRunner().invoke(app, ["simulate", "--t-end", "1", "--json", "--alpha", "140",
                                      "--set", "m_l=0.3"])
    assert result.exit_code == 0, result.output
    params = json.loads(result.stdout)["parameters"]
    assert set(params) == set(FIELDS)
    assert params["alpha"] == 140 and params["m_l"] == 0.3 and params["t_end"] == 1
    default = Config()
    assert params["k"] == default.spine.k and params["phi"] == default.walker.phi
    assert params["l_c"] == pytest.approx(0.75) and params["I_l"] == pytest.approx(0.3 * 1.5**2 / 12)


def test_table_title_names_the_changed_parameters_whole():
    """The title lists what differs from the defaults, each NAME=VALUE on one line."""
    args = ["simulate", "--t-end", "1", "--alpha", "140", "--kappa", "0.6", "--set", "k=800",
            "--set", "c=3", "--set", "m_l=0.3", "--set", "cable=tension_only"]
    result = CliRunner().invoke(app, args, terminal_width=60)
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    for item in ("alpha=140", "kappa=0.6", "k=800", "c=3", "m_l=0.3", "cable=tension_only",
                 "t_end=1"):
        assert any(item in line for line in lines), item
    assert "I_l" not in result.stdout  # follows m_l: not a parameter that was set
    plain = CliRunner().invoke(app, ["simulate", "--t-end", "40"])
    assert "the model's defaults" in plain.stdout


# ---- nothing lost silently, nothing silent for long ---------------------------------------------


def test_sweep_without_store_or_export_says_nothing_is_saved(tmp_path):
    """A sweep with neither --store nor --export warns once, on stderr, that nothing will be saved;
    with --export it does not."""
    args = ["sweep", "--grid", "t_end=0.5,1", "--workers", "1", "--no-progress", "--json"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "nothing will be saved" in lines[0]
    kept = CliRunner().invoke(app, [*args, "--export", str(tmp_path / "s.nc")])
    assert kept.exit_code == 0 and "nothing will be saved" not in kept.stderr


def test_cold_kernel_cache_is_announced(monkeypatch):
    """One note on stderr when the kernels compile first; nothing when they are cached."""
    from spinewalk.cli import common

    monkeypatch.setattr(common, "kernels_cold", lambda: True)
    cold = CliRunner().invoke(app, ["simulate", "--t-end", "0.5", "--json"])
    assert cold.exit_code == 0
    assert cold.stderr.strip() == "compiling kernels, once (~20 s)..."
    monkeypatch.setattr(common, "kernels_cold", lambda: False)
    warm = CliRunner().invoke(app, ["simulate", "--t-end", "0.5", "--json"])
    assert warm.exit_code == 0 and warm.stderr == ""


def test_cold_cache_detection_reads_numba_cache(tmp_path):
    """An empty NUMBA_CACHE_DIR has no compiled kernel: cold. The tests' own cache (wherever
    this process keeps it: the source tree, or its own NUMBA_CACHE_DIR as in a fresh-clone
    check) is warm once the kernels ran here."""
    code = "from spinewalk.cli.common import kernels_cold; print(kernels_cold())"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    cold = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert cold.stdout.strip() == "True", cold.stderr
    CliRunner().invoke(app, ["simulate", "--t-end", "0.5", "--json"])  # warms this process's cache
    warm = subprocess.run([sys.executable, "-c", code], env=dict(os.environ), capture_output=True,
                          text=True)
    assert warm.stdout.strip() == "False", warm.stderr


def test_cli_import_leaves_the_heavy_stacks_alone():
    """Start-up: the command line imports plots, studies and analyses only in their commands
    (true before the split too: a guard that it stays so)."""
    code = ("import sys, spinewalk.cli; print(' '.join(m for m in ('matplotlib', 'dask', 'zarr', "
            "'spinewalk.studies.sweep', 'spinewalk.analysis.gait', 'spinewalk.plots.figures') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "", out.stdout + out.stderr


# ---- spinewalk params ---------------------------------------------------------------------------


def test_params_lists_every_parameter_with_unit_default_and_range():
    """The rods' angle lies in (0, 180) deg and the crossing in (0, 1) of L (docs/model.md,
    Eq. 23); defaults are the paper's best point alpha = 150, kappa = 0.8."""
    result = CliRunner().invoke(app, ["params", "--json"])
    assert result.exit_code == 0, result.output
    rows = {r["name"]: r for r in json.loads(result.stdout)}
    assert set(rows) == set(FIELDS)
    assert rows["alpha"]["unit"] == "deg" and rows["alpha"]["default"] == 150
    assert rows["alpha"]["allowed"] == "(0, 180)"
    assert rows["kappa"]["allowed"] == "(0, 1)" and rows["kappa"]["default"] == 0.8
    assert rows["t_end"]["unit"] == "s" and rows["k"]["unit"] == "N/m"
    assert rows["cable"]["choices"] == ["linear", "tension_only"]
    assert all(r["description"] for r in rows.values())
    table = CliRunner().invoke(app, ["params"], terminal_width=160)
    assert table.exit_code == 0
    for name in FIELDS:
        assert f" {name} " in table.stdout, name
    assert "(0, 180)" in table.stdout and "N/m" in table.stdout
    one = CliRunner().invoke(app, ["params", "phi", "--json"])
    assert [r["name"] for r in json.loads(one.stdout)] == ["phi"]
    assert CliRunner().invoke(app, ["params", "nope"]).exit_code == 2


def test_the_console_script_ends_at_once_with_its_files_whole_and_its_exit_codes(tmp_path):
    """``spinewalk`` ends its process without the interpreter's teardown (cli.main): what the
    command wrote must still be whole (a netCDF file xarray reads back with every sample, a CSV
    with its last line, the JSON on stdout), and the exit codes stay 0 and 2 (bad input)."""
    script = Path(sys.executable).with_name("spinewalk")
    if not script.exists():
        pytest.skip("the console script is not installed in this environment")
    nc, csv = tmp_path / "run.nc", tmp_path / "run.csv"
    for out in (nc, csv):
        done = subprocess.run([str(script), "simulate", "--t-end", "2", "--out", str(out),
                               "--json"], capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["outcome"] == "walking"
    with xr.open_dataset(nc) as ds:
        assert ds.sizes["time"] == 401  # 2 s at the default 200 Hz, both ends
    rows = csv.read_text().splitlines()
    assert len(rows) == 402 and rows[-1].count(",") == rows[0].count(",")
    bad = subprocess.run([str(script), "simulate", "--set", "k=-1"], capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1

"""The examples/ folder: each TOML file runs through the command its header names, and the
quick-start notebook executes on this interpreter with physically sensible results.

The TOML runs go through the real command line in-process (typer's CliRunner) at their full
40 s: a run takes ~50 ms, and "walking" and the gait period are only decided over the whole run.
"""

import json
import math
import re
import shlex
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest
import xarray as xr
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import AsyncKernelManager
from nbclient import NotebookClient
from typer.testing import CliRunner

import spinewalk as sw
from spinewalk.cli import app
from spinewalk.model.params import FIELDS, SECTIONS, load_toml
from spinewalk.studies.sweep import load_sweep_toml

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NOTEBOOK = EXAMPLES / "quickstart.ipynb"
# The default run's speed [m/s]: the project's reference value, which its independent
# implementation checks hold to 1e-9 (a regression pin of this model, not a paper value).
DEFAULT_SPEED_MPS = 0.9087479275786
PIN_TOL = 1e-9
# Energy balance (E(t) - E(0) + losses) / E(0) of a 40 s run. Linear cables: DOP853 at
# rtol = atol = 1e-10 closes it to ~1e-9. Tension-only cables: the force has a kink where a cable
# goes slack, which the integrator's error estimate does not see; ~3e-7 there, so 1e-5.
ENERGY_TOL = {"linear": 1e-8, "tension_only": 1e-5}
# Cell timeout [s]: the first import in a fresh kernel may compile the numba kernels (~20 s
# alone, over a minute on a loaded 2-core machine).
CELL_TIMEOUT_S = 600


def cli_json(*args: str) -> dict:
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout.strip().splitlines()[-1])


def header_command(path: Path) -> str:
    """The command a file's header names after 'Run it:'."""
    match = re.search(r"^# Run it:\s+(spinewalk .+)$", path.read_text(), re.MULTILINE)
    assert match, f"{path.name}: no '# Run it: spinewalk ...' line in the header"
    return match.group(1)


def run_header(name: str, *extra: str) -> dict:
    """Run the command in the file's header (with examples/ resolved, in the current directory)
    through the CLI, with ``extra`` options, and return its JSON report."""
    words = shlex.split(header_command(EXAMPLES / name))
    assert words[0] == "spinewalk"
    args = [str(EXAMPLES / w.removeprefix("examples/")) if w.startswith("examples/") else w
            for w in words[1:]]
    return cli_json(*args, *extra)


def test_every_example_names_a_command_that_reads_it():
    """Each TOML file's header says which command runs it, with the file's own path."""
    files = sorted(EXAMPLES.glob("*.toml"))
    assert len(files) >= 5
    for path in files:
        command = header_command(path)
        option = ("--grid-file" if command.startswith("spinewalk sweep") else
                  "--space" if command.startswith("spinewalk optimize") else "--config")
        assert f"{option} examples/{path.name}" in command, (path.name, command)


def test_optimize_design_is_a_valid_search(tmp_path):
    """optimize_design.toml's header command starts a study over its five parameters with a
    stable-cycle constraint (3 trials here, in memory)."""
    words = shlex.split(header_command(EXAMPLES / "optimize_design.toml"))[1:]
    words = [w.replace("examples/", f"{EXAMPLES}/") for w in words]
    words[words.index("--trials") + 1] = "3"
    report = cli_json(*words, "--storage", "memory", "--workers", "1")
    assert report["n_trials"] == 3 and report["constraints"] == ["stable"]
    assert [s.partition("=")[0] for s in report["space"]] == ["alpha", "kappa", "k", "c", "m_l"]


def test_default_walker_documents_every_parameter_at_its_default():
    """default_walker.toml lists every parameter of the model (set, or commented out where the
    default follows another parameter) with a comment, a [unit] for every number, and each value
    it sets is the model's default: the file is the default walker, and stays complete."""
    path = EXAMPLES / "default_walker.toml"
    lines = path.read_text().splitlines()
    defaults = {name: SECTIONS[FIELDS[name]].model_fields[name].default for name in FIELDS}
    for name in FIELDS:
        line = next((ln for ln in lines if re.match(rf"^#?\s*{name}\s*=", ln)), None)
        assert line is not None, f"{name} is missing from {path.name}"
        comment = line.lstrip("# ").partition("#")[2]
        assert len(comment.split()) >= 3, f"{name}: no comment saying what it is in '{line}'"
        if not isinstance(defaults[name], (str, bool)):
            assert re.search(r"\[.+\]", comment), f"{name}: no [unit] in '{line}'"
    for name, value in load_toml(path).items():
        assert value == defaults[name], name


@pytest.mark.numerics
def test_default_walker_toml_is_the_default_run(default_run):
    """The file's run equals the default run bit for bit, and walks at the reference speed."""
    summary = run_header("default_walker.toml")
    assert summary["outcome"] == "walking"
    assert summary["gait_period"] == 1
    assert summary["speed_mps"] == default_run.summary()["speed_mps"]
    assert summary["speed_mps"] == pytest.approx(DEFAULT_SPEED_MPS, abs=PIN_TOL)


@pytest.mark.numerics
@pytest.mark.parametrize("name, cable, speed", [("stiff_spine", "linear", 0.867),
                                                ("tension_only_cables", "tension_only", 0.986)])
def test_variant_walks_a_clean_period_1_gait(name, cable, speed):
    """A variant walks period-1 with both feet loaded throughout (normal force > 0, no lift-off),
    closes its energy balance, and moves one step length 2 R sin(pi / N) per step period (a
    rimless wheel's kinematics). The speed is the header's "about" value (a regression pin,
    to its 3 digits)."""
    path = EXAMPLES / f"{name}.toml"
    assert load_toml(path).get("cable", "linear") == cable
    s = run_header(path.name)
    assert (s["outcome"], s["cause"], s["gait_period"]) == ("walking", "reached t_end", 1)
    assert s["min_normal_force_N"] > 0 and s["lift_off_time_s"] is None
    assert abs(s["energy_residual_rel"]) < ENERGY_TOL[cable]
    w = sw.Walker()
    assert s["step_length_m"] == pytest.approx(2 * w.R * math.sin(math.pi / w.N), rel=1e-12)
    # Period 1: both wheels advance one step length each step period (to the gait tolerance).
    assert s["speed_mps"] * s["step_period_s"] == pytest.approx(s["step_length_m"], rel=1e-6)
    assert s["speed_mps"] == pytest.approx(speed, abs=5e-4)
    assert f"{speed:.3f} m/s" in path.read_text()


def test_variant_comments_tell_what_table_one_cables_do():
    """The files' comments say why they change c (and k): with Table I's damping the stiff spine
    lifts a foot, and with Table I's cables the tension-only spine collapses. Both claims hold."""
    stiff = run_header("stiff_spine.toml", "--set", "c=5")
    assert stiff["min_normal_force_N"] < 0 and stiff["lift_off_time_s"] is not None
    slack = run_header("tension_only_cables.toml", "--set", "k=500", "--set", "c=5")
    assert slack["outcome"] == "collapsed" and slack["t_end_s"] < 1.0
    comments = " ".join((EXAMPLES / "tension_only_cables.toml").read_text().replace("#", " ").split())
    assert slack["cause"] in comments


def test_small_sweep_runs_and_agrees_with_single_runs(tmp_path, default_run):
    """The 2 x 3 sweep: 5 walking, 1 collapsed (soft cables at the wide X, as its header says);
    its k = 500, alpha = 150 point is the default walker, equal to the single run bit for bit."""
    assert header_command(EXAMPLES / "small_sweep.toml").endswith("--workers 1")
    nc = tmp_path / "small.nc"
    report = run_header("small_sweep.toml", "--export", str(nc))
    assert report["dims"] == {"k": 2, "alpha": 3}
    assert report["outcomes"] == {"walking": 5, "collapsed": 1}
    ds = xr.open_dataset(nc)
    names = np.asarray(ds["outcome"].attrs["labels"], dtype=object)
    assert names[int(ds["outcome"].sel(k=200.0, alpha=150)) + 1] == "collapsed"
    assert float(ds["speed_mps"].sel(k=500.0, alpha=150)) == default_run.summary()["speed_mps"]


def test_fig4_grid_is_the_papers():
    """Fig. 4's grid: alpha = 90..175 deg in 5 deg steps, and kappa = d / L for the paper's
    d = 0.1 .. 1.4 m in 0.1 m steps with L = 1.5 m."""
    grid, base = load_sweep_toml(EXAMPLES / "fig4_sweep.toml")
    assert grid["alpha"] == list(range(90, 180, 5))
    np.testing.assert_allclose(grid["kappa"], np.arange(1, 15) * 0.1 / 1.5, rtol=1e-15)
    assert base == {"t_end": 40.0}


@pytest.mark.slow
def test_fig4_sweep_runs(tmp_path, monkeypatch, default_run):
    """The whole Fig. 4 sweep through the header's command (its store and export land in the
    working directory, here tmp_path; at most 2 workers): 252 points, all computed; outcome counts
    200 walking / 52 collapsed (regression pin, as in docs/reproduction/report.md); the paper's
    best cell (150 deg, 12/15) is the default walker, equal to the single run bit for bit."""
    monkeypatch.chdir(tmp_path)
    report = run_header("fig4_sweep.toml", "--workers", "2")
    assert report["points"] == 252 and report["pending"] == 0
    assert report["outcomes"] == {"walking": 200, "collapsed": 52}
    assert report["store"] == "fig4.zarr" and (tmp_path / "fig4.zarr").is_dir()
    best = xr.open_dataset(tmp_path / "fig4.nc")["speed_mps"].sel(alpha=150, kappa=12 / 15)
    assert float(best) == default_run.summary()["speed_mps"]


# ---- the notebook -------------------------------------------------------------------------------

PROBE = """import json as _json
print(_json.dumps({
    "run_speed": summary["speed_mps"], "run_period": summary["step_period_s"],
    "cycle_speed": cycle.speed_mps, "cycle_period": cycle.step_period_s,
    "stable": cycle.stable, "radius": cycle.spectral_radius,
    "moduli": [abs(m) for m in cycle.multipliers], "neutral": cycle.neutral.tolist(),
    "sweep_outcomes": outcome_counts(ds),
    "sweep_default": float(ds.speed_mps.sel(alpha=150, kappa=0.8)),
}))"""


def stream_text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.output_type == "stream")


def kernel_manager(tmp_path: Path) -> AsyncKernelManager:
    """A kernel on this interpreter. nbclient asks jupyter_client for the notebook's kernelspec
    name ("python3"); a KernelSpecManager with no kernel directories answers with ipykernel's
    built-in spec, whose argv starts with sys.executable, so neither a user's nor a system's
    "python3" kernelspec can put the notebook on another Python. Its sockets are IPC files in
    tmp_path: the kernel opens no TCP port."""
    specs = KernelSpecManager(kernel_dirs=[])
    assert specs.get_kernel_spec("python3").argv[0] == sys.executable
    return AsyncKernelManager(kernel_name="python3", kernel_spec_manager=specs, transport="ipc",
                              ip=str(tmp_path / "kernel"))


@pytest.mark.numerics
@pytest.mark.slow
def test_quickstart_notebook_runs_and_its_numbers_are_physical(tmp_path):
    """The notebook executes without error in a fresh kernel (as saved: no outputs). Its summary
    shows the walking default at the speed its text states, which is the step length over the
    step period (period-1 kinematics); the plot cell draws a figure; the limit cycle is stable,
    and is what the 40 s run settled on (same speed and step period); the sweep's default point
    equals the single run."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), "saved with outputs"
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    stated = float(re.search(r"\*\*(\d\.\d+) m/s\*\*", text).group(1))

    nb.cells.append(nbformat.v4.new_code_cell(PROBE))
    NotebookClient(nb, km=kernel_manager(tmp_path), timeout=CELL_TIMEOUT_S,
                   resources={"metadata": {"path": str(EXAMPLES)}}).execute()

    summary_cell = next(c for c in code if "traj.summary()" in c.source)
    printed = dict(line.split(None, 1) for line in stream_text(summary_cell).splitlines())
    assert printed["outcome"].strip() == "walking"
    speed = float(printed["speed_mps"])
    assert speed == pytest.approx(stated, abs=5e-5)  # the text gives 4 decimals
    assert speed == pytest.approx(DEFAULT_SPEED_MPS, abs=PIN_TOL)
    period = float(printed["step_period_s"])
    assert speed * period == pytest.approx(float(printed["step_length_m"]), rel=1e-6)

    plot_cell = next(c for c in code if "plt.show()" in c.source)
    assert any("image/png" in o.get("data", {}) for o in plot_cell.outputs)
    assert "walking" in stream_text(next(c for c in code if "stiff_spine.toml" in c.source))

    probe = json.loads(stream_text(nb.cells[-1]).strip().splitlines()[-1])
    assert probe["stable"] and probe["radius"] < 1
    moduli = np.array(probe["moduli"])[~np.array(probe["neutral"])]
    assert moduli.max() == pytest.approx(probe["radius"], rel=1e-12)
    # After 95 steps at a contraction of ~0.62 per step the run sits on the cycle far below
    # these tolerances; what is left is Newton's and the integrator's error.
    assert probe["cycle_speed"] == pytest.approx(probe["run_speed"], rel=1e-8)
    assert probe["cycle_period"] == pytest.approx(probe["run_period"], rel=1e-8)
    assert probe["sweep_outcomes"] == {"walking": 4}
    assert probe["sweep_default"] == probe["run_speed"]

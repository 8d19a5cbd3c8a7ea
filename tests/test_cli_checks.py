"""The command line refuses what cannot work before doing any work, in one line with exit code 2.

Each command's work (the simulation, the sweep, the continuation, ...) is replaced by a function
that fails the test if it is called: a refusal must come from the checks made up front, so that a
bad output path never costs a finished computation.
"""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from spinewalk.cli import app

WORK = {  # command -> the module attribute that does its work (looked up when the command runs)
    "simulate": ("spinewalk.simulate", "simulate"),
    "sweep": ("spinewalk.studies.sweep", "run_sweep"),
    "reproduce": ("spinewalk.studies.reproduce", "reproduce"),
    "gait": ("spinewalk.analysis.gait", "limit_cycle"),
    "continue": ("spinewalk.analysis.gait", "continuation"),
    "basin": ("spinewalk.analysis.basins", "basin"),
    "modes": ("spinewalk.analysis.modes", "spine_modes"),
}


@pytest.fixture
def no_work(monkeypatch):
    """Every command's work raises; the check must refuse first."""
    import importlib

    def forbidden(*args, **kwargs):
        raise AssertionError("the command started its work before refusing its input")

    # Every module imported before any is patched: one imported while `simulate` is patched
    # (analysis.gait imports analysis.cycles, which binds `simulate` by name) would keep the
    # patch for the rest of the session.
    modules = {module: importlib.import_module(module) for module, _ in WORK.values()}
    for module, name in WORK.values():
        monkeypatch.setattr(modules[module], name, forbidden)
    monkeypatch.setattr("spinewalk.analysis.modes.resonance_study", forbidden)


def refuse(args: list[str], *words: str) -> str:
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), lines
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


# ---- output and input paths ---------------------------------------------------------------------


@pytest.mark.parametrize("args, named", [
    (["simulate", "--plot", "{tmp}/nodir/run.png"], "nodir"),
    (["simulate", "--out", "{tmp}/nodir/run.nc"], "nodir"),   # today a PermissionError
    (["simulate", "--out", "{tmp}/afile/run.nc"], "afile"),   # a file where a directory must be
    (["simulate", "--out", "{tmp}/adir"], "adir"),            # a directory where a file must be
    (["sweep", "--grid", "k=100,200", "--export", "{tmp}/nodir2/x.nc"], "nodir2"),
    (["sweep", "--grid", "k=100,200", "--store", "{tmp}/afile/s.zarr"], "afile"),
    (["reproduce", "--out", "{tmp}/afile/sub"], "afile"),     # cannot be made under a file
    (["reproduce", "--out", "{tmp}/afile"], "afile"),         # is a file
    (["gait", "--plot", "{tmp}/nodir/g.png"], "nodir"),
    (["continue", "phi", "--to", "0.05", "--plot", "{tmp}/nodir/b.png"], "nodir"),
    (["basin", "--plot", "{tmp}/nodir/b.svg"], "nodir"),
    (["modes", "--plot", "{tmp}/nodir/m.pdf"], "nodir"),
    (["simulate", "--config", "{tmp}/adir"], "adir"),         # today an IsADirectoryError
    (["sweep", "--grid-file", "{tmp}/adir"], "adir"),
    (["sweep", "--grid", "k=100,200", "--export", "{tmp}/x.zarr"], "x.zarr"),  # no such format
])
def test_bad_paths_are_refused_before_any_work(tmp_path, no_work, args, named):
    """A path that cannot be written (or read) is named in the one-line error."""
    (tmp_path / "afile").write_text("a file, not a directory")
    (tmp_path / "adir").mkdir()
    refuse([a.format(tmp=tmp_path) for a in args], named)


def test_reproduce_refuses_a_non_empty_directory_unless_forced(tmp_path, no_work, monkeypatch):
    """Files of the user's in --out are not overwritten silently."""
    out = tmp_path / "paper"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    refuse(["reproduce", "--out", str(out)], str(out), "--force")
    called = []

    class Done:
        report = out / "report.md"
        files: list = []

    monkeypatch.setattr("spinewalk.studies.reproduce.reproduce",
                        lambda path, **kw: called.append(path) or Done())
    result = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--force"])
    assert result.exit_code == 0, result.output
    assert called == [out]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert CliRunner().invoke(app, ["reproduce", "--out", str(empty)]).exit_code == 0


# ---- values -------------------------------------------------------------------------------------


@pytest.mark.parametrize("args, words", [
    (["continue", "phi", "--to", "nan"], ["--to", "finite"]),
    (["continue", "phi", "--to", "0.1"], ["--to", "start value"]),  # phi's default is 0.1
    (["continue", "k", "--to", "200", "--set", "k=200"], ["--to", "start value"]),
    (["continue", "phi", "--to", "0.05", "--ds", "0"], ["--ds"]),
    (["continue", "phi", "--to", "0.05", "--ds", "-1"], ["--ds"]),
    (["continue", "phi", "--to", "0.05", "--ds-max", "inf"], ["--ds-max"]),
    # a slope of 2 rad is steeper than vertical: outside phi's range (-pi/2, pi/2)
    (["continue", "phi", "--to", "2"], ["--to", "phi", "(-1.5708, 1.5708)"]),
    (["continue", "kappa", "--to", "1.2"], ["--to", "kappa", "(0, 1)"]),
    (["continue", "mass_ratio", "--to", "-1"], ["--to", "mass_ratio"]),
    (["basin", "--workers", "0"], ["--workers"]),
    (["basin", "--x", "dtheta_r=nan,1"], ["--x", "nan"]),
    (["basin", "--y", "dtheta_f=1,inf"], ["--y", "inf"]),
    (["modes", "--workers", "0", "--grid", "alpha=140,150", "--grid", "kappa=0.8"], ["--workers"]),
    (["modes", "--grid", "alpha=140,200", "--grid", "kappa=0.8"], ["alpha", "(0, 180)"]),
    (["sweep", "--grid", "k=100,200", "--workers", "0"], ["--workers"]),
    (["reproduce", "--workers", "0", "--out", "{tmp}/r"], ["--workers"]),
    (["simulate", "--alpha", "nan"], ["alpha"]),
])
def test_bad_values_are_refused_before_any_work(tmp_path, no_work, args, words):
    """Values outside the model's ranges (model/params.py) or with no meaning are refused,
    the same way by every command."""
    refuse([a.format(tmp=tmp_path) for a in args], *words)


def test_sweep_checks_its_export_before_computing(tmp_path, monkeypatch):
    """Today the sweep runs to the end and then crashes on the export, losing the result."""
    ran = []
    monkeypatch.setattr("spinewalk.studies.sweep.run_sweep", lambda *a, **k: ran.append(a))
    refuse(["sweep", "--grid", "k=100,200", "--export", str(tmp_path / "nodir2" / "x.nc")],
           "nodir2")
    assert ran == []

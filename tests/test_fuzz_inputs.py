"""Bad input at every entry point, fuzzed with hypothesis: ``--set``, TOML files (``--config``,
``--grid-file``, ``--space``), sweep grids, optimize search spaces, objectives and constraints,
and the explorer's form fields (docs/reliability.md).

The property is the same everywhere: an input either passes every check and reaches the work, or
the command exits with code 2 and one line ``error: ...`` that names the field, with no
traceback and no output file begun. The commands run in-process (typer's CliRunner), and the
work itself is replaced by a stub that records what reached it (the tests check the checks, and
each example costs milliseconds); the stub sits where the work begins, after every check of the
real code path. Each test states its example budget; together they take well under a minute.
"""

from __future__ import annotations

import json
import math
import re
import string
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from helpers import budget
from spinewalk.cli import app
from spinewalk.cli.common import one_line
from spinewalk.model.params import FIELDS, SECTIONS, ParameterError, make_config

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                      HealthCheck.too_slow])
NAMES = list(FIELDS)


class Reached(Exception):
    """Raised by the stubbed work: the input passed every check."""


@pytest.fixture
def stubs(monkeypatch):
    """The work of simulate, sweep and optimize replaced by stubs that raise Reached (after the
    sweep's own grid check and the optimizer's checks, so that those are fuzzed too)."""
    import importlib

    from spinewalk.studies.grid import make_sweep

    # (import_module gives the module: the package's `simulate` attribute is the function)
    simulate_module = importlib.import_module("spinewalk.simulate")
    sweep_module = importlib.import_module("spinewalk.studies.sweep")
    search_study = importlib.import_module("spinewalk.search.study")

    reached: list = []

    def simulate(*args, **params):
        reached.append(params)
        raise Reached

    def run_sweep(grid, base=None, **options):
        reached.append(make_sweep(grid, base))  # the real first step of run_sweep
        raise Reached

    def open_storage(url, stale_after_s=60):  # optimize checked everything before it opens
        reached.append(url)
        raise Reached

    monkeypatch.setattr(simulate_module, "simulate", simulate)
    monkeypatch.setattr(sweep_module, "run_sweep", run_sweep)
    monkeypatch.setattr(search_study, "open_storage", open_storage)
    return reached


def invoke(args: list[str]):
    """Run ``spinewalk ARGS`` in-process: ('ok', None) when the work was reached, else
    ('error', the one line), failing on a traceback, another exit code or more lines."""
    result = CliRunner().invoke(app, args)
    if isinstance(result.exception, Reached):
        return "ok", None
    assert result.exit_code == 2, (args, result.exit_code, result.output, result.exception)
    assert not isinstance(result.exception, Exception) or isinstance(result.exception,
                                                                     SystemExit), result.exception
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), (args, result.output)
    assert "Traceback" not in result.output
    return "error", lines[0]


# ---- values: what a user might type, and what a fuzzer would ----------------------------------

NUMBER_TEXTS = st.sampled_from(
    ["0", "-0", "1", "-1", "0.5", "150", "180", "1e-3", "1e300", "-1e300", "1e309", "1e-320",
     "inf", "-inf", "nan", "NaN", "1/3", "14/15", "1/0", "0x10", "1_000", "9" * 30,
     "9" * 5000, "1e999999999", "-1e-999999999", "3.", ".5", "+2", "1e", "e5", "1.2.3", " 7 "])
WORD_TEXTS = st.sampled_from(["true", "false", "True", "linear", "tension_only", "rest_shape",
                              "balance", "none", "sine", "phase", "", " ", "=", "a=b", "[x]",
                              "'quoted'", "\"", "\\", "\x00", "é", "🙂", "\n", "null"])
VALUE_TEXTS = st.one_of(NUMBER_TEXTS, WORD_TEXTS, st.text(max_size=40))
NAME_TEXTS = st.one_of(st.sampled_from(NAMES), st.sampled_from(list(SECTIONS)),
                       st.text(alphabet=string.ascii_letters + "_ =.", max_size=12),
                       st.text(max_size=12))


def names_field(line: str, name: str) -> bool:
    """Whether an error line names the parameter it is about (as printed: control characters
    escaped), or says the input is malformed."""
    return one_line(name) in line or "malformed" in line


# ---- --set ------------------------------------------------------------------------------------


@settings(max_examples=budget(200), **SETTINGS)
@given(pairs=st.lists(st.tuples(NAME_TEXTS, VALUE_TEXTS), min_size=1, max_size=4))
def test_set_values_and_names(stubs, tmp_path_factory, pairs):
    """``simulate --set NAME=VALUE ...`` with any names and values: the run is reached only with
    parameters make_config accepts; otherwise one line naming a parameter that was set, and no
    --out file begun. (200 examples.)"""
    out = tmp_path_factory.mktemp("set") / "run.nc"
    args = ["simulate", "--out", str(out)]
    for name, value in pairs:
        args += ["--set", f"{name}={value}"]
    kind, line = invoke(args)
    if kind == "ok":
        make_config(**stubs[-1])  # what reached the run is valid
    else:
        given_names = [f"{n}={v}".partition("=")[0].strip() for n, v in pairs]  # as read
        assert any(names_field(line, n) for n in given_names if n) or "malformed" in line, line
    assert not out.exists()


# ---- TOML files ---------------------------------------------------------------------------------


def toml_value(value) -> str:
    """A TOML literal for a Python value (inline tables for dicts)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return ("nan" if math.isnan(value) else "inf" if value == math.inf
                else "-inf" if value == -math.inf else repr(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def toml_text(doc: dict) -> str:
    """A TOML document: scalars first, then each dict as a [table]."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict)]
    for key, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{json.dumps(key)}]")
            lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


SCALARS = st.one_of(st.booleans(), st.integers(min_value=-(2**63), max_value=2**63 - 1),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=30),
                    NUMBER_TEXTS, WORD_TEXTS)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=12)
KEYS = st.one_of(st.sampled_from(NAMES), st.text(max_size=10))
TABLES = st.dictionaries(KEYS, VALUES, max_size=5)


def documents(extra_tables: list[str]):
    """TOML documents of parameters (right and wrong names, any types, nested values), with
    model sections and ``extra_tables`` (such as [grid]) as tables."""
    sections = st.sampled_from(list(SECTIONS) + extra_tables + ["unknown", "walker.sub"])
    return st.one_of(
        st.dictionaries(KEYS, VALUES, max_size=5),
        st.dictionaries(sections, st.one_of(TABLES, VALUES), max_size=4),
        st.builds(lambda flat, tables: {**flat, **tables}, st.dictionaries(KEYS, SCALARS,
                                                                           max_size=3),
                  st.dictionaries(sections, TABLES, max_size=3)))


RAW_FILES = st.one_of(
    st.binary(max_size=200),
    st.sampled_from([b"alpha = " + b"[" * 3000 + b"]" * 3000,  # nested far beyond any use
                     b"alpha = {a = " * 2000 + b"1" + b"}" * 2000,
                     b"alpha = 1\nalpha = 2\n", b"[walker]\n[walker]\n", b"\xff\xfe\x00a",
                     b"alpha = \"" + b"x" * 100_000 + b"\"", b"[grid]\nalpha = 1e999999999\n"]))


def keys_of(doc) -> set[str]:
    """Every key of a document, at any depth."""
    if isinstance(doc, dict):
        return set(doc) | set().union(*(keys_of(v) for v in doc.values()))
    if isinstance(doc, list):
        return set().union(*(keys_of(v) for v in doc))
    return set()


def names_file_or_key(line: str, path: Path, doc, *words: str) -> bool:
    """Whether an error about a file names the file, one of its keys (for raw bytes, a word of
    them) or one of ``words``; and is no longer than a line can be read (the message cuts a
    long value)."""
    keys = keys_of(doc) if not isinstance(doc, bytes) else set(
        re.findall(r"\w+", doc.decode("utf-8", "replace")))
    def named(key: str) -> bool:  # as a word of the line ('l_c', l_c), not inside another
        return bool(key) and re.search(rf"(?<!\w){re.escape(one_line(key))}(?!\w)", line) is not None

    return len(line) < 2000 and (one_line(str(path)) in line or any(named(k) for k in keys)
                                 or any(w in line for w in words))


def write_doc(tmp: Path, doc) -> Path:
    path = tmp / "input.toml"
    if isinstance(doc, bytes):
        path.write_bytes(doc)
    else:
        try:
            path.write_text(toml_text(doc), encoding="utf-8", errors="surrogatepass")
        except UnicodeEncodeError:
            path.write_bytes(toml_text(doc).encode("utf-8", "surrogatepass"))
    return path


@settings(max_examples=budget(200), **SETTINGS)
@given(doc=st.one_of(documents([]), RAW_FILES))
def test_config_files(stubs, tmp_path_factory, doc):
    """``simulate --config FILE`` with valid TOML of wrong types, unknown names and sections,
    nested or huge values, and with files that are not TOML at all: the run is reached only with
    valid parameters; otherwise one line naming the file. (200 examples.)"""
    path = write_doc(tmp_path_factory.mktemp("config"), doc)
    kind, line = invoke(["simulate", "--config", str(path)])
    if kind == "ok":
        make_config(**stubs[-1])
    else:
        assert names_file_or_key(line, path, doc), line


# ---- sweep grids ---------------------------------------------------------------------------------

SPEC_PARTS = st.one_of(NUMBER_TEXTS, st.sampled_from(["", "a", "1:2", "log", "int"]))
GRID_SPECS = st.one_of(
    st.builds(lambda p: ":".join(p), st.lists(SPEC_PARTS, min_size=1, max_size=4)),
    st.builds(lambda p: ",".join(p), st.lists(st.one_of(NUMBER_TEXTS, WORD_TEXTS), min_size=1,
                                              max_size=4)),
    st.text(max_size=20))


@settings(max_examples=budget(200), **SETTINGS)
@given(grids=st.lists(st.tuples(NAME_TEXTS, GRID_SPECS), min_size=1, max_size=3))
def test_sweep_grid_options(stubs, tmp_path_factory, grids):
    """``sweep --grid NAME=SPEC ... --store S`` with any names and specs (ranges that never end,
    overflow, underflow or hold billions of points, fractions, lists of words): the sweep is
    reached only with a grid make_sweep accepts; otherwise one line naming the axis, and no
    store begun. (200 examples.)"""
    store = tmp_path_factory.mktemp("grid") / "s.zarr"
    args = ["sweep", "--store", str(store), "--workers", "1", "--no-progress"]
    for name, spec in grids:
        args += ["--grid", f"{name}={spec}"]
    kind, line = invoke(args)
    if kind == "error":
        names = [f"{n}={v}".partition("=")[0].strip() for n, v in grids]  # as the CLI reads them
        assert any(names_field(line, n) for n in names if n) or "--grid" in line, line
    assert not store.exists()


@settings(max_examples=budget(150), **SETTINGS)
@given(doc=st.one_of(documents(["grid"]),
                     st.builds(lambda g, rest: {"grid": g, **rest},
                               st.dictionaries(KEYS, st.one_of(GRID_SPECS, VALUES), max_size=3),
                               st.dictionaries(KEYS, SCALARS, max_size=2)),
                     RAW_FILES))
def test_sweep_grid_files(stubs, tmp_path_factory, doc):
    """``sweep --grid-file FILE``: [grid] tables of any axes (lists, specs, {start, stop, step}
    of any types), parameters beside them, files that are not TOML: reached only with a valid
    sweep, else one line naming the file or the axis. (150 examples.)"""
    path = write_doc(tmp_path_factory.mktemp("gridfile"), doc)
    kind, line = invoke(["sweep", "--grid-file", str(path), "--workers", "1", "--no-progress"])
    if kind == "error":
        assert names_file_or_key(line, path, doc, "grid"), line


# ---- optimize ------------------------------------------------------------------------------------

PARAM_SPECS = st.one_of(
    st.builds(lambda p: ":".join(p), st.lists(SPEC_PARTS, min_size=1, max_size=4)),
    st.builds(lambda p: ",".join(p), st.lists(st.one_of(NUMBER_TEXTS, WORD_TEXTS), min_size=1,
                                              max_size=3)),
    st.text(max_size=20))
OBJECTIVES = st.one_of(
    st.builds("{}:{}".format, st.sampled_from(["speed_mps", "step_period_s", "spectral_radius",
                                               "robustness", "min_slope", "outcome", "x", ""]),
              st.sampled_from(["max", "min", "MAX", "", "up", "max:min"])),
    st.text(max_size=20))
CONSTRAINTS = st.one_of(
    st.sampled_from(["walking", "no_lift_off", "stable", "speed_mps>=0.5", "speed_mps<=nan",
                     "speed_mps>=1e999", "outcome<=1", "alpha>=3", "speed_mps=1", ">=1",
                     "walking,stable"]),
    st.builds("{}{}{}".format, st.sampled_from(["speed_mps", "x", ""]),
              st.sampled_from(["<=", ">=", "<", "=="]), NUMBER_TEXTS),
    st.text(max_size=20))


@settings(max_examples=budget(200), **SETTINGS)
@given(params=st.lists(st.tuples(NAME_TEXTS, PARAM_SPECS), min_size=1, max_size=3),
       objectives=st.lists(OBJECTIVES, max_size=2), constraints=st.lists(CONSTRAINTS, max_size=2),
       sampler=st.sampled_from([None, "tpe", "cmaes", "nsga2", "random", "grid", "x"]))
def test_optimize_options(stubs, tmp_path_factory, params, objectives, constraints, sampler):
    """``optimize --param ... --objective ... --constraint ... [--sampler]``: the study is
    opened only when every name, range, objective, constraint and sampler is valid; otherwise
    one line naming the field, and no study file created. (200 examples.)"""
    db = tmp_path_factory.mktemp("opt") / "study.db"
    args = ["optimize", "--storage", f"sqlite:///{db}", "--trials", "3", "--no-progress"]
    for name, spec in params:
        args += ["--param", f"{name}={spec}"]
    for text in objectives:
        args += ["--objective", text]
    for text in constraints:
        args += ["--constraint", text]
    if sampler:
        args += ["--sampler", sampler]
    kind, line = invoke(args)
    if kind == "error":
        words = [f"{n}={v}".partition("=")[0].strip() for n, v in params]
        words += [o.partition(":")[0].strip() for o in objectives]
        words += [c.strip() for c in constraints] + [sampler or "", "--param", "--objective",
                                                     "--constraint", "--sampler", "objective",
                                                     "constraint", "sampler"]
        assert any(w and one_line(w) in line for w in words), line
    assert not db.exists()


@settings(max_examples=budget(150), **SETTINGS)
@given(doc=st.one_of(
    documents(["param", "optimize"]),
    st.builds(lambda p, o, rest: {"param": p, "optimize": o, **rest},
              st.dictionaries(KEYS, st.one_of(PARAM_SPECS, st.lists(SCALARS, max_size=3), VALUES),
                              max_size=3),
              st.dictionaries(st.sampled_from(["objective", "constraint", "other"]),
                              st.one_of(OBJECTIVES, CONSTRAINTS, st.lists(st.one_of(
                                  OBJECTIVES, CONSTRAINTS), max_size=2), VALUES), max_size=2),
              st.dictionaries(KEYS, SCALARS, max_size=2)),
    RAW_FILES))
@example(doc={"param": {"m": [[]]}, "optimize": {}})  # choices that cannot be hashed
def test_optimize_space_files(stubs, tmp_path_factory, doc):
    """``optimize --space FILE``: [param] and [optimize] tables of any content, parameters beside
    them, files that are not TOML: the study is opened only when all is valid, else one line
    naming the file or the field; no study file created. (150 examples.)"""
    tmp = tmp_path_factory.mktemp("space")
    path, db = write_doc(tmp, doc), tmp / "study.db"
    kind, line = invoke(["optimize", "--space", str(path), "--storage", f"sqlite:///{db}",
                         "--no-progress"])
    if kind == "error":
        assert names_file_or_key(line, path, doc, "--param", "objective", "constraint"), line
    assert not db.exists()


# ---- the explorer's form ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def form():
    from spinewalk.explore.form import DesignForm

    return DesignForm(lambda: None)


@settings(max_examples=budget(200), **SETTINGS)
@given(entries=st.dictionaries(st.sampled_from(NAMES), VALUE_TEXTS, min_size=1, max_size=4))
def test_form_fields(form, entries):
    """Any text typed into the design form's fields: the form gives a valid Config (the one
    make_config gives for the same values) or none, with a message next to a field it names or
    under the form, never an exception. (200 examples.)"""
    for f in form.fields.values():
        f.set(f.info["default"])
    typed = {}
    for name, text in entries.items():
        f = form.fields[name]
        if hasattr(f.input, "options"):  # a menu: only its choices can be picked in a browser
            continue
        if isinstance(f.input.value, bool):
            continue
        f.set(text)  # (as typed; no run)
        f.input.value = text
        typed[name] = text
    config = form.config()
    shown = [f.message.object for f in form.fields.values() if "sw-error" in f.message.object]
    if config is None:
        assert shown or "sw-form-error" in form.message.object
    else:
        assert not shown
        assert config == make_config(**form.values())


def test_form_field_errors_name_their_field(form):
    """A value out of range, not a number, or overflowing shows its message next to that field,
    naming it (three fields, three kinds of bad value)."""
    for name, text, words in (("alpha", "190", "less than 180"), ("k", "abc", "valid number"),
                              ("kappa", "1e999999999", "kappa")):
        for f in form.fields.values():
            f.set(f.info["default"])
        form.fields[name].input.value = text
        assert form.config() is None
        message = form.fields[name].message.object
        assert "sw-error" in message and words in message, message


def test_a_huge_exponent_fails_at_once():
    """A number with an exponent of a billion digits' worth (1e999999999) is refused as out of
    range in a grid and a search space at once, rather than computed exactly (which takes hours):
    each check returns in well under a second."""
    import time

    from spinewalk.search.space import parse_param
    from spinewalk.studies.grid import parse_grid_spec

    for call in (lambda: parse_grid_spec("alpha=1e999999999:2:1"),
                 lambda: parse_grid_spec("alpha=1:2:1e-999999999"),
                 lambda: parse_param("alpha=1e999999999:170"),
                 lambda: parse_grid_spec("alpha=1/1" + "0" * 5000 + ":1:1")):
        t0 = time.perf_counter()
        with pytest.raises(ParameterError, match="grid 'alpha|--param 'alpha"):
            call()
        assert time.perf_counter() - t0 < 1.0


# ---- terrain files -----------------------------------------------------------------------------

CSV_HEADERS = st.one_of(st.sampled_from(["x,h", "h,x", "x,h,extra", " x , h ", "x", "h", "x,z",
                                         "X,H", "x;h", "", "x,h,x"]),
                        st.text(alphabet="xhz, ;\t", max_size=8))
CSV_CELLS = st.one_of(NUMBER_TEXTS, WORD_TEXTS,
                      st.floats(allow_nan=True, allow_infinity=True).map(repr),
                      st.integers(-5, 60).map(str))
CSV_ROWS = st.lists(st.lists(CSV_CELLS, min_size=0, max_size=3).map(",".join), max_size=8)
# Profiles that may well be valid: increasing x from before the walker's start (2.3 m) with h = 0
# there, then small bumps, so that the valid path (the run reached) is fuzzed too.
VALID_PROFILES = st.lists(st.floats(-0.05, 0.05), min_size=1, max_size=6).map(
    lambda hs: "x,h\n-1,0\n2.5,0\n" + "".join(f"{3 + k},{h!r}\n" for k, h in enumerate(hs)))


@settings(max_examples=budget(150), **SETTINGS)
@given(content=st.one_of(
    st.builds(lambda head, rows: "\n".join([head, *rows]) + "\n", CSV_HEADERS, CSV_ROWS),
    VALID_PROFILES, st.binary(max_size=200)))
def test_terrain_files(stubs, tmp_path_factory, content):
    """``simulate --set terrain_file=FILE`` with CSV of any header (missing, reordered or extra
    columns), any cells (numbers that overflow, nan, inf, words, empty), rows of any length, valid
    profiles with bumps, and bytes that are not text: the run is reached only with a profile
    whose x strictly increases, whose values are finite and which is 0 under the walker's start;
    otherwise one line naming terrain_file and the file. (150 examples.)"""
    path = tmp_path_factory.mktemp("terrain") / "ground.csv"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8", errors="surrogatepass")
    kind, line = invoke(["simulate", "--set", f"terrain_file={path}"])
    if kind == "ok":
        from spinewalk.model.terrain import front_start_x, read_profile

        config = make_config(**stubs[-1])  # what reached the run is valid
        x, h = read_profile(path)
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(h)) and np.all(np.diff(x) > 0)
        assert np.interp(front_start_x(config), x, h) == 0 and np.all(h[x <= 2.3] == 0)
    else:
        assert "terrain_file" in line and one_line(str(path)) in line, line

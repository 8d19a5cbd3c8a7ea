"""Validated parameters: defaults from docs/model.md and one clear message for every bad input."""

import math

import pytest
from typer.testing import CliRunner

import spinewalk as sw
from spinewalk.cli import app
from spinewalk.model.params import load_toml, parse_assignment


def test_defaults_are_model_md():
    """The defaults are docs/model.md's Parameters tables; l_c = L/2 and I_l = m_l L^2/12 (a uniform
    rod) follow L and m_l unless set."""
    cfg = sw.make_config()
    w, s, r = cfg.walker, cfg.spine, cfg.run
    assert (w.m, w.I, w.R, w.L, w.g, w.phi, w.N, w.m_l) == (0.5, 0.0625, 0.5, 1.5, 9.81, 0.1, 8,
                                                            0.5)
    assert w.lc == 0.75 and w.Il == pytest.approx(0.5 * 1.5 ** 2 / 12)
    assert (s.alpha, s.kappa, s.a, s.k, s.c, s.cable) == (150, 0.8, 0, 500, 5, "linear")
    assert r.t_end == 40
    # I_l and l_c follow m_l and L unless set.
    cfg = sw.make_config(m_l=2.0, L=1.0)
    assert cfg.walker.lc == 0.5 and cfg.walker.Il == pytest.approx(2.0 / 12)
    assert sw.make_config(l_c=0.2).walker.lc == 0.2


BAD = [
    ({"m": 0}, "'m'"), ({"m": -1}, "'m'"), ({"R": -0.5}, "'R'"), ({"L": 0}, "'L'"),
    ({"m_l": 0}, "'m_l'"), ({"I": -1}, "'I'"), ({"N": 2}, "'N'"), ({"N": 8.5}, "'N'"),
    ({"alpha": 0}, "'alpha'"), ({"alpha": 180}, "'alpha'"), ({"alpha": -10}, "'alpha'"),
    ({"kappa": 1.0}, "'kappa'"), ({"kappa": 0}, "'kappa'"), ({"kappa": 0.1, "a": 0.2}, "'a'"),
    ({"a": -0.1}, "'a'"), ({"m": math.nan}, "'m'"), ({"k": math.inf}, "'k'"),
    ({"phi": 2.0}, "'phi'"), ({"t_end": -1}, "'t_end'"), ({"cable": "rope"}, "'cable'"),
    ({"l_c": 2.0}, "l_c"), ({"l_c": 0.0, "I_l": 0.0}, "I_l"), ({"bogus": 1}, "unknown"),
]


@pytest.mark.parametrize("params, needle", BAD)
def test_bad_parameters_raise_one_clear_error(params, needle):
    """Each out-of-range, non-finite, unknown or shape-breaking value (docs/model.md, Parameters) is one
    ParameterError, a ValueError, naming the field."""
    with pytest.raises(sw.ParameterError) as info:
        sw.simulate(**params)
    assert needle in str(info.value)
    assert isinstance(info.value, ValueError)


def test_range_is_named_in_the_message():
    """The message gives the allowed range in interval notation, e.g. alpha's (0, 180)."""
    with pytest.raises(sw.ParameterError, match=r"allowed: \(0, 180\)"):
        sw.make_config(alpha=200)


def test_toml_flat_and_sectioned(tmp_path):
    """TOML flat or in [walker]/[spine]/[run] tables gives the same flat parameters; an unknown key,
    a key in the wrong table and broken TOML are each refused, saying which."""
    flat = tmp_path / "flat.toml"
    flat.write_text('alpha = 140\nk = 200.0\ncable = "tension_only"\n')
    assert load_toml(flat) == {"alpha": 140, "k": 200.0, "cable": "tension_only"}
    sec = tmp_path / "sec.toml"
    sec.write_text("[spine]\nalpha = 140\n[run]\nt_end = 5\n")
    assert load_toml(sec) == {"alpha": 140, "t_end": 5}
    bad = tmp_path / "bad.toml"
    bad.write_text("alpha = 140\nspeed = 3\n")
    with pytest.raises(sw.ParameterError, match="unknown parameter 'speed'"):
        load_toml(bad)
    wrong_section = tmp_path / "wrong.toml"
    wrong_section.write_text("[walker]\nalpha = 140\n")
    with pytest.raises(sw.ParameterError, match=r"'alpha' in \[walker\]"):
        load_toml(wrong_section)
    broken = tmp_path / "broken.toml"
    broken.write_text("alpha = = 1\n")
    with pytest.raises(sw.ParameterError, match="not valid TOML"):
        load_toml(broken)


def test_set_assignments():
    """--set NAME=VALUE parses numbers, texts and booleans by the field's type; a missing name, value
    or "=", and an unknown name, are refused."""
    assert parse_assignment("k=200") == ("k", 200)
    assert parse_assignment("phi=0.05") == ("phi", 0.05)
    assert parse_assignment("cable=tension_only") == ("cable", "tension_only")
    assert parse_assignment("stop_on_lift_off=true") == ("stop_on_lift_off", True)
    for text in ["k", "k=", "=3", "speed=1"]:
        with pytest.raises(sw.ParameterError):
            parse_assignment(text)


CLI_BAD = [
    ["--alpha", "200"], ["--kappa", "1.5"], ["--set", "N=2"], ["--set", "N=8.5"],
    ["--set", "m=-1"], ["--set", "m=nan"], ["--set", "k"], ["--set", "foo=1"],
    ["--kappa", "0.1", "--set", "a=0.5"], ["--config", "/no/such/file.toml"],
    ["--out", "run.txt"], ["--plot", "fig.bmp"],
]


@pytest.mark.parametrize("args", CLI_BAD)
def test_cli_bad_input_exits_2_with_one_message(args):
    """Every bad command-line input (range, type, unknown name, shape, missing file, suffix) exits 2
    with an error message and no traceback."""
    result = CliRunner().invoke(app, ["simulate", *args])
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert "error" in result.output.lower() or "invalid" in result.output.lower()


def test_cli_unknown_key_in_toml(tmp_path):
    """An unknown key in a --config file exits 2 and names the key."""
    cfg = tmp_path / "run.toml"
    cfg.write_text("alpha = 140\nwheels = 2\n")
    result = CliRunner().invoke(app, ["simulate", "--config", str(cfg)])
    assert result.exit_code == 2 and "unknown parameter 'wheels'" in result.output

"""Presets (``--preset NAME``, ``spinewalk.preset``): a preset only sets parameters, explicit
values win over it, and a bad name is one clear error (exit code 2)."""

import json

import pytest
from typer.testing import CliRunner

import spinewalk as sw
from spinewalk.cli import app
from spinewalk.model.params import FIELDS, Config
from spinewalk.model.presets import PRESETS, Preset, get_preset


def test_model_preset_is_the_default_config():
    """`model` is docs/model.md's defaults: the same checked Config as no preset at all."""
    assert sw.preset("model") == Config()
    assert dict(get_preset("model").params) == {}


def test_every_preset_names_real_parameters_and_builds_a_checked_config():
    """Each preset's parameters are docs/model.md names, and its Config carries those values."""
    for p in PRESETS.values():
        assert set(p.params) <= set(FIELDS)
        flat = p.config().flat()
        for name, value in p.params.items():
            assert flat[name] == value


def test_a_preset_with_an_unknown_parameter_is_refused_when_defined():
    """A typo in a preset is found when the preset is defined, with a did-you-mean."""
    with pytest.raises(ValueError, match="did you mean 'kappa'"):
        Preset("bad", "a typo", "test", {"kapa": 0.5})


def test_explicit_values_win_over_the_preset(monkeypatch):
    """--set and the named flags are applied after the preset (a preset is a starting point)."""
    monkeypatch.setitem(PRESETS, "test-shape", Preset("test-shape", "test", "test",
                                                     {"alpha": 120.0, "kappa": 0.6}))
    assert sw.preset("test-shape", kappa=0.7).flat()["kappa"] == 0.7
    out = CliRunner().invoke(app, ["simulate", "--preset", "test-shape", "--set", "kappa=0.7",
                                   "--t-end", "0.5", "--json"])
    assert out.exit_code == 0, out.output
    got = json.loads(out.stdout)
    assert got["parameters"]["alpha"] == 120.0 and got["parameters"]["kappa"] == 0.7


def test_unknown_preset_is_one_line_and_exit_code_2():
    """A misspelt preset gets exit code 2 and one line that suggests the known name."""
    out = CliRunner().invoke(app, ["simulate", "--preset", "modle", "--json"])
    assert out.exit_code == 2
    assert out.stderr.strip().splitlines() == ["error: unknown preset 'modle'; did you mean "
                                               "'model'?"]
    listing = CliRunner().invoke(app, ["presets", "nope"])
    assert listing.exit_code == 2


def test_presets_json_lists_every_parameter_each_preset_sets():
    """`spinewalk presets --json` is the PRESETS table: names, sources and every value set."""
    out = CliRunner().invoke(app, ["presets", "--json"])
    assert out.exit_code == 0
    rows = json.loads(out.stdout)
    assert [r["name"] for r in rows] == list(PRESETS)
    for r in rows:
        assert r["params"] == dict(PRESETS[r["name"]].params)
        assert r["summary"] and r["source"]


def test_level_efficient_meets_its_goal():
    """`level-efficient` is what its summary claims: it walks the whole 40 s on level ground
    (phi = 0) with at most 16 legs, at >= 0.5 m/s for a mechanical cost of transport <= 0.05, no
    stance foot lifting off, its energy balance closed to 1e-8 of E(0); and 100 times tighter
    integrator tolerances give the same outcome, speed and cot to 1e-3 (the gait is the
    walker's, not an artefact of the integrator's error)."""
    p = get_preset("level-efficient")
    config = p.config(output_rate=0.0)
    assert config.walker.phi == 0.0 and config.walker.N <= 16 and config.run.t_end == 40.0
    s = sw.simulate(config).summary()
    assert s["outcome"] == "walking" and s["t_end_s"] == 40.0
    assert s["speed_mps"] >= 0.5
    assert s["cot"] <= 0.05
    assert s["min_normal_force_N"] > 0
    assert abs(s["energy_residual_rel"]) <= 1e-8
    tight = sw.simulate(p.config(output_rate=0.0, rtol=1e-12, atol=1e-12)).summary()
    assert tight["outcome"] == "walking"
    assert abs(tight["speed_mps"] - s["speed_mps"]) <= 1e-3
    assert abs(tight["cot"] - s["cot"]) <= 1e-3

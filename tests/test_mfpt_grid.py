"""The MFPT of a grid of designs, the rough-ground objectives and the study's report, against
what they are defined from: the runs simulated one by one, the estimate of their counts, and the
95 % intervals of the numbers the report compares."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from spinewalk import make_config, simulate
from spinewalk.analysis.mfpt import mfpt_grid, run_params
from spinewalk.analysis.mfpt_stats import hazard_change, mfpt_estimate
from spinewalk.analysis.robustness import report
from spinewalk.cli import app
from spinewalk.model.params import ParameterError
from spinewalk.search.objectives import MFPT_RUNS, MFPT_STEPS, Plan, evaluate, parse_objective
from spinewalk.search.study import make_search

RUNS, STEPS = 3, 15


def _one_by_one(params: dict, runs: int, steps: int) -> tuple[int, int]:
    """S and F of ``runs`` runs simulated one at a time (terrain_seed 0 ..), each capped."""
    base = run_params(make_config(**params), steps)
    total = failed = 0
    for seed in range(runs):
        s = simulate(make_config(**base, terrain_seed=seed)).summary()
        total += s["n_steps_front"]
        failed += s["outcome"] != "walking"
    return total, failed


def test_each_designs_mfpt_is_the_estimate_of_its_own_runs():
    """A grid over k: each design's S, F and MFPT are those of its runs simulated one by one on
    terrain_seed 0 .. runs - 1 (the same terrains for every design)."""
    ds = mfpt_grid({"k": [500.0, 2000.0]}, {"terrain_sigma": 0.06}, runs=RUNS, max_steps=STEPS,
                   workers=1)
    for i, k in enumerate([500.0, 2000.0]):
        S, F = _one_by_one({"terrain_sigma": 0.06, "k": k}, RUNS, STEPS)
        assert int(ds["steps"].values[i]) == S and int(ds["failures"].values[i]) == F
        e = mfpt_estimate(S, F)
        got = float(ds["mfpt_steps"].values[i])
        assert (np.isnan(got) and e.mfpt_steps is None) or got == pytest.approx(e.mfpt_steps)
    assert ds.attrs["runs"] == RUNS and ds.attrs["max_steps"] == STEPS


def test_each_designs_memory_check_is_that_of_its_own_runs():
    """On ground rough enough that most of 12 runs fail (sigma = 0.1), each design's check of
    memoryless failures is :func:`hazard_change` of its runs simulated one by one."""
    runs, steps = 12, 15
    ds = mfpt_grid({"k": [2000.0]}, {"terrain_sigma": 0.1}, runs=runs, max_steps=steps,
                   workers=1)
    base = run_params(make_config(terrain_sigma=0.1, k=2000.0), steps)
    summaries = [simulate(make_config(**base, terrain_seed=seed)).summary()
                 for seed in range(runs)]
    want = hazard_change([s["n_steps_front"] for s in summaries],
                         [s["outcome"] != "walking" for s in summaries])
    assert want["memoryless"] is not None  # enough failures for a verdict
    assert float(ds["hazard_ratio"].values[0]) == pytest.approx(want["hazard_ratio"], rel=1e-12)
    assert float(ds["hazard_ci_low"].values[0]) == pytest.approx(want["hazard_ratio_ci95"][0],
                                                                 rel=1e-12)


def test_a_grid_cannot_sweep_what_the_runs_set():
    with pytest.raises(ParameterError, match="terrain_seed"):
        mfpt_grid({"terrain_seed": [0, 1]}, {"terrain_sigma": 0.03})
    with pytest.raises(ParameterError, match="needs a grid"):
        mfpt_grid({}, {"terrain_sigma": 0.03})
    # Nor take them as fixed parameters, which each run would overwrite (as mfpt refuses them).
    with pytest.raises(ParameterError, match="mfpt sets terrain_seed"):
        mfpt_grid({"k": [500.0]}, {"terrain_sigma": 0.03, "terrain_seed": 3})


def test_mfpt_grid_on_the_command_line_prints_every_design():
    result = CliRunner().invoke(app, ["mfpt", "--grid", "c=5,20", "--runs", str(RUNS),
                                      "--max-steps", str(STEPS), "--workers", "1", "--set",
                                      "terrain_sigma=0.06", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["grid"] == {"c": [5.0, 20.0]} and len(out["points"]) == 2
    S, F = _one_by_one({"terrain_sigma": 0.06, "c": 20.0}, RUNS, STEPS)
    assert out["points"][1]["steps"] == S and out["points"][1]["failures"] == F
    bad = CliRunner().invoke(app, ["mfpt", "--grid", "c=5,20", "--method", "mesh"])
    assert bad.exit_code == 2 and "Monte Carlo" in bad.output


def test_the_mfpt_objective_is_the_estimate_on_its_fixed_terrains():
    """optimize's mfpt: MFPT_RUNS runs on terrain_seed 0 .., MFPT_STEPS steps each: the
    estimate S / F of those runs (or S / 3.689 without a failure)."""
    base = {"terrain_sigma": 0.08}
    got = evaluate(base, {}, Plan((parse_objective("mfpt"),)))
    S, F = _one_by_one(base, MFPT_RUNS, MFPT_STEPS)
    e = mfpt_estimate(S, F)
    want = e.mfpt_steps if e.mfpt_steps is not None else e.mfpt_lower
    assert got["measures"]["mfpt"] == pytest.approx(want, rel=1e-12)
    assert parse_objective("mfpt").direction == "max"
    assert parse_objective("gsn").direction == "min"
    assert parse_objective("sigma_mfpt").direction == "max"


def test_the_mfpt_objective_needs_rough_ground():
    with pytest.raises(ParameterError, match="rough ground"):
        make_search(["k=200:2000"], ["mfpt"])
    assert make_search(["k=200:2000"], ["mfpt"], base={"terrain_sigma": 0.03}) is not None
    assert make_search(["terrain_sigma=0.01:0.05"], ["mfpt"]) is not None


def _row(value, lo, hi, lower=None):
    return {"mfpt_steps": value, "ci_low": lo, "ci_high": hi, "mfpt_lower": lower,
            "failures": 1, "steps": 10}


def test_the_report_calls_a_difference_only_where_the_intervals_part():
    """'survives longer' needs the other's interval wholly above the best's; overlapping
    intervals are reported as not distinguishable; ratios only between two estimates."""
    best = [_row(100.0, 80.0, 120.0), _row(10.0, 8.0, 12.0)]
    longer = [_row(300.0, 200.0, 400.0), _row(11.0, 9.0, 13.0)]
    same = [_row(110.0, 90.0, 130.0), _row(None, 20.0, None, lower=20.0)]
    numbers = {"plan": {"sigmas": [0.02, 0.04], "runs": 10, "max_steps": 50, "sigma_map": 0.04},
               "spines": {"best": {"points": best}, "longer": {"points": longer},
                          "same": {"points": same}},
               "fig4": [{"alpha": 150.0, "kappa": 0.8, **_row(10.0, 8.0, 12.0)}],
               "k": [{"k": 500.0, **_row(10.0, 8.0, 12.0)}],
               "c": [{"c": 5.0, **_row(10.0, 8.0, 12.0)}]}
    text = report(numbers)
    assert "- longer: survives longer than the paper's best at sigma = 0.02 m;" in text
    assert "- same: survives longer than the paper's best at sigma = 0.04 m;" in text
    assert "n/a (a bound only)" in text and "3x" in text
    # No point carries a memory check (too few failures): none is counted as checked.
    assert "Of the 9 points, 0 have 10 failures or more" in text


def test_the_report_counts_the_points_whose_failures_are_not_memoryless():
    """A point is not memoryless where its hazard ratio's interval leaves out 1 (either side);
    an unbounded upper end (None) still holds 1."""
    rows = [{**_row(100.0, 80.0, 120.0), "hazard_ratio": r, "hazard_ci_low": lo,
             "hazard_ci_high": hi}
            for r, lo, hi in ((0.5, 0.3, 0.8), (1.1, 0.7, 1.6), (3.0, 1.4, None), (2.0, 0.9, None))]
    numbers = {"plan": {"sigmas": [0.02, 0.03, 0.04, 0.05], "runs": 10, "max_steps": 50,
                        "sigma_map": 0.04},
               "spines": {"best": {"points": rows}},
               "fig4": [{"alpha": 150.0, "kappa": 0.8, **_row(10.0, 8.0, 12.0)}],
               "k": [{"k": 500.0, **_row(10.0, 8.0, 12.0)}],
               "c": [{"c": 5.0, **_row(10.0, 8.0, 12.0)}]}
    assert "Of the 7 points, 4 have 10 failures or more" in report(numbers)
    assert "at 2 of them it differs at 95 %" in report(numbers)

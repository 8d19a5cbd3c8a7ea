"""spinewalk.optimize: the search space, objectives, samplers on analytic objectives, the graded
penalty, the Pareto front and the report (docs/optimize.md)."""

from __future__ import annotations

import json
import math

import pytest

import spinewalk as sw
from spinewalk.model.params import ParameterError
from spinewalk.search.objectives import (
    BOUNDS,
    Plan,
    evaluate,
    parse_constraint,
    parse_objective,
    perturbed_starts,
)
from spinewalk.search.space import make_space, parse_param

# ---- an analytic objective (no simulation): the samplers' machinery on a known optimum --------

ALPHA_STAR, KAPPA_STAR = 137.0, 0.42


def quadratic(base, params, plan):
    """f = -((alpha - 137) / 10)^2 - ((kappa - 0.42) / 0.1)^2, maximal (0) at (137, 0.42)."""
    f = -((params["alpha"] - ALPHA_STAR) / 10) ** 2 - ((params["kappa"] - KAPPA_STAR) / 0.1) ** 2
    return {"values": [f], "feasible": True, "measures": {"f": f}}


def two_objectives(base, params, plan):
    """(alpha, alpha + k / 100), the first maximised, the second minimised: a trade-off in
    alpha, while a lower k is always better."""
    a, k = params["alpha"], params["k"]
    return {"values": [a, a + k / 100], "feasible": True, "measures": {}}


SPACE = ["alpha=90:175", "kappa=1/15:14/15"]


def test_exported_function():
    """sw.optimize is the function (not a module of the same name), loaded lazily."""
    assert callable(sw.optimize) and sw.optimize.__name__ == "optimize"


@pytest.mark.parametrize("sampler, n, tol_alpha, tol_kappa", [
    ("tpe", 80, 4.0, 0.05), ("cmaes", 80, 4.0, 0.05), ("random", 200, 10.0, 0.12)])
def test_samplers_find_the_analytic_optimum(sampler, n, tol_alpha, tol_kappa):
    """A quadratic with its maximum at (alpha, kappa) = (137, 0.42) inside the box: each sampler
    lands near it (random search within its expected spacing for n points)."""
    r = sw.optimize(SPACE, ["speed_mps:max"], n_trials=n, sampler=sampler, seed=1, workers=1,
                    evaluator=quadratic)
    best = r.best[0]["params"]
    assert r.n_trials == n and len(r.best) == 1
    assert abs(best["alpha"] - ALPHA_STAR) < tol_alpha
    assert abs(best["kappa"] - KAPPA_STAR) < tol_kappa


def test_grid_sampler_finds_the_best_grid_point():
    """The grid sampler tries every point of a 5 x 5 grid once and the best is the grid point
    nearest the quadratic's optimum."""
    r = sw.optimize(["alpha=130,135,140,145,150", "kappa=0.2,0.3,0.4,0.5,0.6"],
                    ["speed_mps:max"], n_trials=100, sampler="grid", seed=0, workers=1,
                    evaluator=quadratic)
    assert r.n_trials == 25
    assert r.best[0]["params"] == {"alpha": 135, "kappa": 0.4}


def test_seed_reproduces_a_study():
    """Two new studies with the same seed and one worker ask the same designs."""
    runs = [sw.optimize(SPACE, ["speed_mps:max"], n_trials=15, seed=7, workers=1,
                        evaluator=quadratic) for _ in range(2)]
    first, second = ([t.params for t in r.study.trials] for r in runs)
    assert first == second


@pytest.mark.slow
def test_seed_reproduces_a_study_on_two_workers():
    """With a seed and two worker processes the trials go in rounds of two, told in the order
    asked, so two new studies ask the same designs whichever worker finishes first (the second
    run's evaluations sleep in the opposite order, to make the finishing order differ)."""
    runs = [sw.optimize(SPACE, ["speed_mps:max"], n_trials=30, seed=7, workers=2,
                        base={"t_end": t_end}, evaluator=sleepy_quadratic)
            for t_end in (40.0, 41.0)]
    first, second = ([t.params for t in sorted(r.study.trials, key=lambda t: t.number)]
                     for r in runs)
    assert len(first) == 30 and first == second  # (without rounds, from trial 19 on they differ)


def sleepy_quadratic(base, params, plan):
    """:func:`quadratic`, after a sleep that depends on the trial's design and on the base's
    t_end (40: the lower alpha of a round finishes last; 41: first)."""
    import time

    late = params["alpha"] / 175 if base["t_end"] == 40.0 else 1 - params["alpha"] / 175
    time.sleep(0.02 + 0.2 * late)
    return quadratic(base, params, plan)


def test_pareto_front_of_two_objectives():
    """For alpha maximised and alpha + k/100 minimised, the front is exactly the non-dominated
    trials (checked by brute force over all trials), found by NSGA-II, the default for two."""
    r = sw.optimize(["alpha=90:175", "k=100:1000"], ["speed_mps:max", "step_period_s:min"],
                    n_trials=40, seed=3, workers=1, evaluator=two_objectives)
    assert r.sampler == "nsga2"
    values = [tuple(t.values) for t in r.study.trials]
    front = [tuple(b["values"]) for b in r.best]

    def dominated(p):
        return any(q[0] >= p[0] and q[1] <= p[1] and q != p for q in values)

    assert front and not any(dominated(p) for p in front)
    assert {p for p in values if not dominated(p)} == set(front)
    assert {tuple(t.values) for t in r.study.best_trials} == set(front)  # Optuna's own front


# ---- the search space -------------------------------------------------------------------------


@pytest.mark.parametrize("spec, kind, low, high", [
    ("alpha=90:175", "float", 90, 175), ("k=100:2000:log", "log", 100, 2000),
    ("N=6:10", "int", 6, 10), ("N=6:10:int", "int", 6, 10), ("kappa=1/15:14/15", "float",
                                                                1 / 15, 14 / 15)])
def test_parse_ranges(spec, kind, low, high):
    """Each spec form gives its kind and bounds (integer parameters always search integers)."""
    d = parse_param(spec)
    assert (d.kind, d.low, d.high) == (kind, pytest.approx(low), pytest.approx(high))


def test_parse_choice():
    """NAME=v1,v2 is a categorical choice with its values typed."""
    d = parse_param("cable=linear,tension_only")
    assert d.kind == "choice" and d.choices == ("linear", "tension_only")
    assert parse_param("N=6,8").choices == (6, 8)


@pytest.mark.parametrize("spec, words", [
    ("alpah=90:175", ["unknown parameter 'alpah'", "alpha"]),
    ("alpha=120:120", ["empty range"]),
    ("alpha=175:90", ["inverted range"]),
    ("k=0:100:log", ["log range needs LO > 0"]),
    ("alpha=90:190", ["alpha = 190", "cannot run"]),
    ("cable=linear,bogus", ["cable = 'bogus'", "cannot run"]),
    ("alpha=90", ["one value is no search"]),
    ("alpha=90:x", ["not a number"]),
])
def test_bad_spaces_are_refused(spec, words):
    """A bad spec is one ParameterError naming the problem."""
    with pytest.raises(ParameterError) as err:
        make_space([spec])
    for w in words:
        assert w in str(err.value)


def test_searched_and_fixed_is_refused():
    """A parameter both searched and set is ambiguous."""
    with pytest.raises(ParameterError, match="both searched"):
        make_space(["alpha=90:175"], {"alpha": 150})


def test_objectives_and_constraints_parse():
    """Summary fields need a direction; derived ones default to their natural one; unknown
    names get a did-you-mean."""
    assert parse_objective("speed_mps:max").direction == "max"
    assert parse_objective("spectral_radius").direction == "min"
    assert parse_objective("robustness").direction == "max"
    with pytest.raises(ParameterError, match="speed_mps"):
        parse_objective("sped_mps:max")
    with pytest.raises(ParameterError, match=":max or :min"):
        parse_objective("speed_mps")
    c = parse_constraint("step_period_s<=0.6")
    assert (c.name, c.op, c.bound) == ("step_period_s", "<=", 0.6)
    with pytest.raises(ParameterError, match="unknown constraint"):
        parse_constraint("flying")


# ---- the graded penalty (short real runs) -----------------------------------------------------

SPEED = Plan((parse_objective("speed_mps:max"),))


def test_penalty_grades_failures_below_every_walking_design():
    """A design that walks scores its speed (> 0); ones that fail score below the bound 0 of a
    maximised speed, the longer-lived (stalled after 3 s) above the one that collapses at once;
    invalid parameters score lowest (-1)."""
    base = {"t_end": 10.0}
    walk = evaluate(base, {"alpha": 150, "kappa": 0.8}, SPEED)
    stall = evaluate(base, {"alpha": 150, "kappa": 0.8, "phi": 0.02}, SPEED)
    fall = evaluate(base, {"alpha": 170, "kappa": 0.9}, SPEED)
    invalid = evaluate(base, {"alpha": 150, "kappa": 0.1, "a": 0.2}, SPEED)
    assert walk["feasible"] and walk["values"][0] == walk["measures"]["speed_mps"] > 0
    assert BOUNDS["speed_mps"][0] == 0.0
    assert stall["outcome"] == "stalled" and fall["outcome"] == "collapsed"
    assert 0 > stall["values"][0] > fall["values"][0] > invalid["values"][0] == -1.0
    assert -1.0 <= fall["values"][0] <= -0.5 and -1.0 <= stall["values"][0] <= -0.5


def test_constraint_violation_scores_between_failures_and_feasible():
    """A walking design missing a bound by v scores bound - v/(1+v)/2, within (-0.5, 0)."""
    plan = Plan(SPEED.objectives, (parse_constraint("step_period_s<=0.3"),))
    r = evaluate({"t_end": 10.0}, {"alpha": 150, "kappa": 0.8}, plan)
    v = r["measures"]["step_period_s"] - 0.3
    assert not r["feasible"] and r["violations"] == [pytest.approx(v)]
    assert r["values"][0] == pytest.approx(-v / (1 + v) / 2)


@pytest.mark.numerics
def test_min_slope_brackets_the_walking_threshold():
    """min_slope is within MIN_SLOPE_TOL above a slope where the design does not walk, and it
    walks at min_slope itself."""
    from spinewalk.search.objectives import MIN_SLOPE_TOL

    plan = Plan((parse_objective("min_slope:min"),))
    r = evaluate({"t_end": 10.0}, {"alpha": 150, "kappa": 0.8}, plan)
    s = r["measures"]["min_slope"]
    assert r["feasible"] and 0 < s <= 0.1
    walks = [sw.simulate(alpha=150, kappa=0.8, t_end=10.0, phi=p, output_rate=0).outcome
             for p in (s, s - MIN_SLOPE_TOL)]
    assert walks[0] is sw.Outcome.WALKING and walks[1] is not sw.Outcome.WALKING


def test_robustness_counts_the_perturbed_starts_that_walk():
    """robustness is the fraction of the documented perturbed starts that walk, the same starts
    every time (a deterministic function of the design)."""
    plan = Plan((parse_objective("robustness"),))
    r = evaluate({"t_end": 5.0}, {"alpha": 150, "kappa": 0.8}, plan)
    config = sw.make_config(alpha=150, kappa=0.8, t_end=5.0, output_rate=0)
    starts = perturbed_starts(config)
    n = sum(sw.simulate(config, state=s).outcome is sw.Outcome.WALKING for s in starts)
    assert r["measures"]["robustness"] == n / len(starts)
    assert [s.qdot.tolist() for s in starts] == [s.qdot.tolist()
                                                 for s in perturbed_starts(config)]


# ---- the report -------------------------------------------------------------------------------


def test_report_resimulates_the_best_design_exactly(tmp_path):
    """The report's best design, evaluated again from scratch, gives exactly its stored value;
    the report has its figures, the limit cycle and the GIF."""
    from spinewalk.search.report import write_report

    r = sw.optimize(["alpha=140:160", "kappa=0.6:0.9"], ["speed_mps:max"], n_trials=8, seed=2,
                    workers=1, base={"t_end": 8.0})
    rep = write_report(r.study, r.search, tmp_path)
    checks = json.loads((tmp_path / "best.json").read_text())
    assert rep.reproduced and checks[0]["identical"]
    assert checks[0]["stored"] == r.best[0]["values"]
    names = {p.name for p in rep.files}
    assert {"history.png", "slice.png", "importance.png", "best_run.png", "cycle.json",
            "best.gif"} <= names
    assert math.isfinite(json.loads((tmp_path / "cycle.json").read_text())["spectral_radius"])


def test_dask_local_cluster_runs_the_trials():
    """The same study on a Dask LocalCluster (the executor layer's) completes its trials with
    the values one process gets (a run is deterministic)."""
    kw = dict(n_trials=4, sampler="grid", base={"t_end": 8.0})
    r = sw.optimize(["alpha=140,150,160,170"], ["speed_mps:max"], dask_local=1, **kw)
    ref = sw.optimize(["alpha=140,150,160,170"], ["speed_mps:max"], workers=1, **kw)
    assert r.n_trials == 4 and r.executor == "dask"

    def values(res):
        return {t.params["alpha"]: t.values for t in res.study.trials}

    assert values(r) == values(ref)

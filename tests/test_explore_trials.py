"""The explorer's optimisation-study view (spinewalk.explore.trials), without a browser: it reads
a real spinewalk optimize study, shows every complete trial, and a click loads exactly the design
the trial ran (the study's fixed parameters with the trial's own on top)."""

import spinewalk as sw
from spinewalk.explore.trials import TrialsView, read_study


def test_a_clicked_trial_loads_the_design_it_ran(tmp_path):
    """Two objectives: the view is the Pareto plot; the picked design re-simulates to the stored
    objective values exactly (the same inputs give the same bits)."""
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    sw.optimize(["alpha=120:160"], ["speed_mps:max", "step_period_s:min"],
                base={"t_end": 8.0, "kappa": 0.7}, n_trials=4, seed=0, workers=1,
                storage=storage, study_name="two")
    trials, objectives, base = read_study(storage, "two")
    assert len(trials) == 4 and objectives == ["speed_mps:max", "step_period_s:min"]
    assert base["kappa"] == 0.7 and base["t_end"] == 8.0
    picked = []
    view = TrialsView(lambda params, what: picked.append((params, what)))
    view.open(storage, "two")
    assert list(view.source.data["number"]) == [t["number"] for t in trials]
    assert list(view.source.data["x"]) == [t["values"][0] for t in trials]  # Pareto: obj 1 vs 2
    view.source.selected.indices = [2]
    params, what = picked[-1]
    assert what == f"trial {trials[2]['number']} of the study"
    assert params == {**base, **trials[2]["params"]}
    s = sw.simulate(output_rate=0.0, **params).summary()
    assert trials[2]["feasible"]  # 8 s: 19 front steps, speed defined
    assert [s["speed_mps"], s["step_period_s"]] == trials[2]["values"]


def test_a_study_that_cannot_be_read_is_a_message():
    """An unknown study is a message in the panel, not an exception in the server."""
    view = TrialsView(lambda params, what: None)
    view.open("sqlite:///:memory:", "nope")
    assert "cannot open study 'nope'" in view.message.object
    view.open("", "")
    assert "give a storage URL" in view.message.object

"""The optimisation-study view of the study panel: a ``spinewalk optimize`` study's history and,
for two objectives, its Pareto front; a click on a trial loads its design into the design panel.

The study is read with Optuna (the storage URL and the study name, as ``spinewalk optimize
--storage --study``); a trial's design is the study's recorded fixed parameters (its ``base``)
with the trial's parameters on top, so the design panel runs exactly the design the trial ran.
"""

from __future__ import annotations

import html
from collections.abc import Callable
from typing import Any

import panel as pn
from bokeh.models import ColumnDataSource, HoverTool, TapTool
from bokeh.plotting import figure
from panel.io.document import unlocked

from .form import PRIMARY

FEASIBLE, INFEASIBLE = "#1f77b4", "#bbbbbb"


def read_study(storage: str, name: str) -> tuple[list[dict[str, Any]], list[str], dict[str, Any]]:
    """(trials, objective specs, fixed parameters) of a recorded study; complete trials only,
    each ``{"number", "values", "params", "feasible"}``. Raises ValueError naming the problem."""
    import optuna

    from ..search.study import FINGERPRINT_ATTR

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = optuna.load_study(study_name=name, storage=storage)
    except Exception as err:  # noqa: BLE001  (an unreachable URL or an unknown study: a message)
        raise ValueError(f"cannot open study {name!r} in {storage}: {err}") from None
    record = study.user_attrs.get(FINGERPRINT_ATTR) or {}
    trials = []
    for t in study.get_trials(deepcopy=False,
                              states=(optuna.trial.TrialState.COMPLETE,)):
        info = t.user_attrs.get("spinewalk", {})
        trials.append({"number": t.number, "values": list(t.values), "params": dict(t.params),
                       "feasible": bool(info.get("feasible", True))})
    return trials, list(record.get("objectives", [])), dict(record.get("base", {}))


class TrialsView:
    """One optimisation study: its history (every objective against the trial number) and its
    Pareto front (two objectives), each trial clickable."""

    def __init__(self, on_pick: Callable[[dict[str, Any], str], None]) -> None:
        self.on_pick = on_pick
        self.storage = pn.widgets.TextInput(name="optimisation study: storage URL",
                                            placeholder="sqlite:///study.db", width=300,
                                            css_classes=["sw-opt-storage"])
        self.name = pn.widgets.TextInput(name="study name", value="spinewalk", width=200,
                                         css_classes=["sw-opt-name"])
        self.load = pn.widgets.Button(name="open study", **PRIMARY,
                                      css_classes=["sw-opt-open"])
        self.message = pn.pane.HTML("", css_classes=["sw-opt-msg"], width=600)
        self.plots = pn.Row()
        self.source = ColumnDataSource({"number": [], "x": [], "y": [], "color": []},
                                       name="sw-trials")
        self.trials: list[dict[str, Any]] = []
        self.base: dict[str, Any] = {}
        self.load.on_click(lambda event: self.open(self.storage.value, self.name.value))
        self.source.selected.on_change("indices", self._tapped)

    def panel(self) -> pn.Column:
        return pn.Column(pn.Row(self.storage, self.name, self.load), self.message, self.plots)

    def open(self, storage: str, name: str) -> None:
        """Read the study (a message, never an exception, for one that cannot be read)."""
        storage, name = (storage or "").strip(), (name or "").strip()
        if not storage or not name:
            self.message.object = "<div style='color:#b00020'>give a storage URL and a name</div>"
            return
        try:
            self.trials, objectives, self.base = self.read(storage, name)
        except ValueError as err:
            self.trials, self.plots.objects = [], []
            self.message.object = f"<div style='color:#b00020'>{_escape(str(err))}</div>"
            return
        self.objectives = objectives or [f"objective {i}" for i in
                                         range(len(self.trials[0]["values"]) if self.trials else 1)]
        self.message.object = (f"<div>{_escape(name)}: {len(self.trials)} complete trials; "
                               f"objectives {', '.join(map(_escape, self.objectives))}; click a "
                               f"trial to load its design</div>")
        with unlocked():
            self._draw()

    def read(self, storage: str, name: str):
        """:func:`read_study` of what the page typed (a subclass checks it first)."""
        return read_study(storage, name)

    def _draw(self) -> None:
        two = len(self.objectives) >= 2
        data = {"number": [t["number"] for t in self.trials],
                "x": [t["values"][0] for t in self.trials] if two else
                [t["number"] for t in self.trials],
                "y": [t["values"][1] if two else t["values"][0] for t in self.trials],
                "color": [FEASIBLE if t["feasible"] else INFEASIBLE for t in self.trials]}
        self.source.selected.indices = []
        self.source.data = data
        title = ("Pareto front: " + " against ".join(self.objectives[:2]) if two
                 else f"history: {self.objectives[0]} by trial")
        f = figure(width=520, height=380, title=title + " (grey: infeasible, penalised)",
                   tools="tap,hover,pan,wheel_zoom,reset", name="sw-opt-plot")
        r = f.scatter("x", "y", source=self.source, color="color", size=7)
        f.select_one(TapTool).renderers = [r]
        f.select_one(HoverTool).tooltips = [("trial", "@number"), ("x", "@x"), ("y", "@y")]
        f.xaxis.axis_label = self.objectives[0] if two else "trial"
        f.yaxis.axis_label = self.objectives[1] if two else self.objectives[0]
        self.plots.objects = [pn.pane.Bokeh(f)]

    def design(self, index: int) -> dict[str, Any]:
        """The parameters of the ``index``-th trial shown: the study's base with its own on top."""
        return {**self.base, **self.trials[index]["params"]}

    def _tapped(self, attr, old, new) -> None:
        if not new:
            return
        trial = self.trials[new[0]]
        self.on_pick(self.design(new[0]), f"trial {trial['number']} of the study")


def _escape(text: str) -> str:
    return html.escape(text, quote=False)

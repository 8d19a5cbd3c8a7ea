"""The study panel: a sweep store as the paper's Fig. 4-like map of a measure and a map of the
outcomes with their causes; a click on a cell loads its parameters into the design panel.

The store is read with :func:`spinewalk.studies.store.open_sweep` and its codes decoded with
:func:`spinewalk.studies.schema.labels` (the one decoder); the point's parameters are the store's
recorded base (``sweep_of_store``) with the cell's grid values on top, so the design panel runs
exactly the point the sweep ran. A store with more than two axes shows a slice: a menu per other
axis picks its value.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import panel as pn
from bokeh.models import ColumnDataSource, HoverTool, LinearColorMapper, TapTool
from bokeh.palettes import Viridis256
from bokeh.plotting import figure
from panel.io.document import unlocked

from ..model.params import ParameterError
from ..plots.style import OUTCOME_COLORS
from ..studies.schema import MEASURES, OUTCOMES, WALKING, labels
from ..studies.store import open_sweep, sweep_of_store
from ..summary import format_value


def _positions(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Cell centres and widths of an axis: its values when numeric (a width from the spacing
    around each), else 0, 1, ... (labels are the values)."""
    if np.issubdtype(values.dtype, np.number) and not np.issubdtype(values.dtype, np.bool_):
        x = values.astype(float)
        if len(x) == 1:
            return x, np.array([max(abs(x[0]) * 0.1, 1.0)]), []
        edges = np.concatenate([[x[0] - (x[1] - x[0]) / 2], (x[1:] + x[:-1]) / 2,
                                [x[-1] + (x[-1] - x[-2]) / 2]])
        return x, np.abs(np.diff(edges)), []
    return np.arange(len(values), dtype=float), np.ones(len(values)), [str(v) for v in values]


class SweepView:
    """One sweep store at a time: the measure map and the outcome map, both clickable."""

    def __init__(self, stores: list[str], on_pick: Callable[[dict[str, Any], str], None]) -> None:
        self.on_pick = on_pick
        self.path = pn.widgets.Select(name="sweep store", options=list(stores),
                                      value=stores[0] if stores else None, width=300,
                                      css_classes=["sw-store"])
        self.other = pn.widgets.TextInput(name="open another store (path)", width=300,
                                          css_classes=["sw-store-path"])
        self.measure = pn.widgets.Select(name="measure", options=[v.name for v in MEASURES],
                                         value="speed_mps", width=200, css_classes=["sw-measure"])
        self.message = pn.pane.HTML("", css_classes=["sw-study-msg"], width=600)
        self.slices = pn.Column()
        self.maps = pn.Row()
        self.ds = None
        self.base: dict[str, Any] = {}
        self.source = ColumnDataSource({"x": [], "y": [], "w": [], "h": []}, name="sw-cells")
        self.path.param.watch(lambda e: self.open(e.new), "value")
        self.other.param.watch(self._typed_path, "value")
        self.measure.param.watch(lambda e: self.draw(), "value")
        self.source.selected.on_change("indices", self._tapped)
        if stores:
            self.open(stores[0])

    def panel(self) -> pn.Column:
        return pn.Column(pn.Row(self.path, self.other, self.measure), self.slices, self.message,
                         self.maps)

    def _typed_path(self, event) -> None:
        path = event.new.strip()
        if not path:
            return
        if path not in self.path.options:
            self.path.options = [*self.path.options, path]
        if self.path.value == path:
            self.open(path)
        else:
            self.path.value = path

    def open(self, path: str | None) -> None:
        """Read the store at ``path`` (a message, never an exception, for one that is not)."""
        if not path:
            return
        try:
            ds = open_sweep(Path(path)).load()
            sweep = sweep_of_store(Path(path))
        except (ParameterError, OSError, ValueError, KeyError) as err:
            self.ds = None
            self.maps.objects = []
            self.message.object = f"<div style='color:#b00020'>{_escape(str(err))}</div>"
            return
        self.ds, self.base = ds, dict(sweep.base)
        dims = list(ds["outcome"].dims)
        self.x_dim = dims[-1]
        self.y_dim = dims[-2] if len(dims) > 1 else None
        menus = []
        for d in dims[:-2]:
            menu = pn.widgets.Select(name=d, options={str(v): i for i, v in
                                                      enumerate(ds[d].values)}, value=0)
            menu.param.watch(lambda e: self.draw(), "value")
            menus.append(menu)
        self.slices.objects = menus
        done = int(ds["done"].values.sum())
        self.message.object = (f"<div>{_escape(path)}: {' x '.join(f'{d} ({ds.sizes[d]})' for d in dims)}"
                               f", {done} of {ds['done'].size} points done; click a cell to load "
                               f"it into the design panel</div>")
        self.draw()

    def _slice(self):
        ds = self.ds
        for menu in self.slices.objects:
            ds = ds.isel({menu.name: menu.value})
        return ds

    def draw(self) -> None:
        if self.ds is None:
            return
        with unlocked():  # the cells' source is a Bokeh model, changed directly
            self._draw()

    def _draw(self) -> None:
        ds = self._slice()
        xs, ws, xlab = _positions(ds[self.x_dim].values)
        if self.y_dim is None:
            ys, hs, ylab = np.zeros(1), np.ones(1), [""]
        else:
            ys, hs, ylab = _positions(ds[self.y_dim].values)
        dims = [self.y_dim, self.x_dim] if self.y_dim else [self.x_dim]
        outcome = ds["outcome"].transpose(*dims)
        texts = labels(outcome).values.reshape(len(ys), len(xs))
        causes = labels(ds["cause"].transpose(*dims)).values.reshape(len(ys), len(xs))
        measure = ds[self.measure.value].transpose(*dims).values.astype(float)
        measure = measure.reshape(len(ys), len(xs))
        walking = outcome.values.reshape(len(ys), len(xs)) == WALKING
        shown = np.where(walking, measure, np.nan)
        iy, ix = np.meshgrid(np.arange(len(ys)), np.arange(len(xs)), indexing="ij")
        iy, ix = iy.ravel(), ix.ravel()
        data = {"x": xs[ix], "y": ys[iy], "w": ws[ix], "h": hs[iy], "ix": ix, "iy": iy,
                "value": shown.ravel(), "value_text": [format_value(float(v)) for v in
                                                       measure.ravel()],
                "outcome": texts.ravel(), "cause": causes.ravel(),
                "color": [OUTCOME_COLORS.get(t, "#cccccc") for t in texts.ravel()],
                "x_value": [str(v) for v in ds[self.x_dim].values[ix]],
                "y_value": [str(v) for v in ds[self.y_dim].values[iy]] if self.y_dim
                else [""] * len(ix)}
        self.source.selected.indices = []
        self.source.data = data
        finite = shown[np.isfinite(shown)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        mapper = LinearColorMapper(palette=Viridis256, low=lo, high=hi if hi > lo else lo + 1,
                                   nan_color="#dddddd")
        name = self.measure.value
        self.maps.objects = [
            pn.pane.Bokeh(self._map(f"{name} (grey: not walking)", {"field": "value",
                                                                      "transform": mapper},
                                    xlab, ylab, "sw-map-measure", mapper)),
            pn.pane.Bokeh(self._map("outcome (hover: cause)", "color", xlab, ylab,
                                    "sw-map-outcome")),
        ]

    def _map(self, title: str, color, xlab, ylab, name: str, mapper=None):
        x_label = self.x_dim
        y_label = self.y_dim or ""
        f = figure(title=title, width=420, height=360, tools="tap,hover,pan,wheel_zoom,reset",
                   x_axis_label=x_label, y_axis_label=y_label, name=name, toolbar_location="above")
        r = f.rect("x", "y", "w", "h", source=self.source, fill_color=color, line_color="white",
                   line_width=0.5, nonselection_fill_alpha=1.0, selection_line_color="black",
                   selection_line_width=2)
        f.select_one(TapTool).renderers = [r]
        hover = f.select_one(HoverTool)
        hover.tooltips = [(self.x_dim, "@x_value"), *([(self.y_dim, "@y_value")] if self.y_dim
                                                       else []),
                          ("outcome", "@outcome"), ("cause", "@cause"),
                          (self.measure.value, "@value_text")]
        if xlab:
            f.xaxis.ticker = list(range(len(xlab)))
            f.xaxis.major_label_overrides = {i: t for i, t in enumerate(xlab)}
        if ylab and self.y_dim:
            f.yaxis.ticker = list(range(len(ylab)))
            f.yaxis.major_label_overrides = {i: t for i, t in enumerate(ylab)}
        if mapper is not None:
            from bokeh.models import ColorBar

            f.add_layout(ColorBar(color_mapper=mapper, width=10), "right")
        f.grid.visible = False
        return f

    def point(self, index: int) -> dict[str, Any]:
        """The parameters of cell ``index`` of the shown map: the store's base and the grid."""
        data = self.source.data
        ds = self._slice()
        params = dict(self.base)
        params[self.x_dim] = ds[self.x_dim].values[data["ix"][index]].item()
        if self.y_dim:
            params[self.y_dim] = ds[self.y_dim].values[data["iy"][index]].item()
        for menu in self.slices.objects:
            params[menu.name] = self.ds[menu.name].values[menu.value].item()
        return params

    def _tapped(self, attr, old, new) -> None:
        if not new:
            return
        i = new[0]
        params = self.point(i)
        where = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in params.items() if k in (self.x_dim, self.y_dim))
        outcome = self.source.data["outcome"][i]
        self.on_pick(params, f"sweep cell {where} ({outcome} in the store)")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;")


__all__ = ["SweepView", "OUTCOMES"]

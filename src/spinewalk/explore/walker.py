"""The walker animated and its linked traces, as Bokeh figures fed by ColumnDataSources.

Each frame is drawn from :func:`spinewalk.plots.animation.walker_geometry` (the model's own
geometry: ``hubs``, ``rod_point``, ``cable_endpoints``), so the picture is the run's state, the
same one ``spinewalk animate`` draws; the cables are coloured by tension on the run's symmetric
scale (:func:`~spinewalk.plots.animation.tension_norm`). A frame change moves only a few points
and the traces' cursor, so playing costs little.

The ground is the run's own, from :func:`spinewalk.plots.ground.ground_lines` as the animation
draws it: the plain slope as a straight line, a terrain profile as its polyline over the x range
the run covers (``sw-ground``), the step terrain as one short segment per foothold in the wheel's
colour (``sw-ground-steps``). It is sent once per run, not per frame.
"""

from __future__ import annotations

import math

import numpy as np
from bokeh.models import ColorBar, ColumnDataSource, LinearColorMapper, Range1d, Span
from bokeh.plotting import figure
from matplotlib import colormaps
from matplotlib.colors import to_hex

from ..model.geometry import CABLES, WHEELS
from ..plots.animation import TENSION_CMAP, tension_norm, walker_geometry
from ..plots.ground import SLOPE_EXTENT_M, WHEEL_COLORS, ground_lines, is_flat, run_extent

FPS = 20  # frames per second of simulated time when playing (the Player's interval is 1/FPS)
MAX_TRACE_POINTS = 1500  # a trace is drawn from at most this many samples (a display, not data)
VIEW_WIDTH_M = 4.0  # width of the walker's view, which follows the hubs [m]
_PALETTE = [to_hex(colormaps[TENSION_CMAP](x)) for x in np.linspace(0, 1, 256)]
_WHEEL_COLORS = dict(zip(WHEELS, WHEEL_COLORS))
_CABLE_COLORS = ("#9467bd", "#2ca02c", "#ff7f0e", "#8c564b")

#: The traces: (title, time-series variable(s)); a variable the run has not is left out, and
#: every other time-series variable can be picked in the extra trace.
TRACES = (("angles [rad]", ("theta", "gamma")), ("cable tension [N]", ("tension",)),
          ("normal force [N]", ("normal_force",)))


def frame_samples(traj) -> np.ndarray:
    """The time-series sample of each animation frame: one every 1/FPS s of simulated time."""
    t = traj.timeseries["time"].values
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    times = np.arange(0.0, t[-1] + 1e-9, 1.0 / FPS)
    return np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1)


class WalkerView:
    """The walker (wheels, legs, rods, cables coloured by tension, the ground) at one frame."""

    def __init__(self, height: int = 330, width: int = 520) -> None:
        self.legs = ColumnDataSource({"xs": [], "ys": [], "color": [], "width": []},
                                     name="sw-legs")
        self.cables = ColumnDataSource({"xs": [], "ys": [], "color": [], "tension": [],
                                        "cable": []}, name="sw-cables")
        self.hubs = ColumnDataSource({"x": [], "y": []}, name="sw-hubs")
        self.ground = ColumnDataSource({"x": [-SLOPE_EXTENT_M, SLOPE_EXTENT_M], "y": [0.0, 0.0]},
                                       name="sw-ground")
        self.steps = ColumnDataSource({"xs": [], "ys": [], "color": []}, name="sw-ground-steps")
        self.x_range, self.y_range = Range1d(-2, 2), Range1d(-1, 2)
        self.aspect = height / width
        f = figure(height=height, width=width, x_range=self.x_range, y_range=self.y_range,
                   toolbar_location=None, title="walker", match_aspect=True,
                   x_axis_label="x [m] (downhill)", y_axis_label="z [m]", name="sw-walker")
        f.line("x", "y", source=self.ground, color="#555555", line_width=1.5)
        f.multi_line("xs", "ys", source=self.steps, color="color", line_width=2)
        f.multi_line("xs", "ys", source=self.legs, color="color", line_width="width")
        f.multi_line("xs", "ys", source=self.cables, color="color", line_width=3)
        f.scatter("x", "y", source=self.hubs, size=8, color="black")
        self.mapper = LinearColorMapper(palette=_PALETTE, low=-1, high=1)
        f.add_layout(ColorBar(color_mapper=self.mapper, title="tension [N]", width=10), "right")
        self.figure = f
        self.traj = None
        self.norm = None

    def show_run(self, traj) -> None:
        """Take a new run: its tension scale and its ground (module docstring)."""
        self.traj = traj
        self.norm = tension_norm(traj)
        self.mapper.update(low=self.norm.vmin, high=self.norm.vmax)
        if is_flat(traj):
            x = np.array([-SLOPE_EXTENT_M, SLOPE_EXTENT_M])
            self.ground.data = {"x": x, "y": -x * math.tan(traj.config.walker.phi)}
            self.steps.data = {"xs": [], "ys": [], "color": []}
            return
        lines = ground_lines(traj, *run_extent(traj, VIEW_WIDTH_M / 2 + traj.config.walker.R))
        shared = [line for line in lines if line.wheel is None]
        steps = [line for line in lines if line.wheel is not None]
        self.ground.data = ({"x": shared[0].x, "y": shared[0].z} if shared else
                            {"x": np.zeros(0), "y": np.zeros(0)})
        self.steps.data = {"xs": [line.x for line in steps], "ys": [line.z for line in steps],
                           "color": [WHEEL_COLORS[line.wheel] for line in steps]}

    def show_frame(self, sample: int) -> dict:
        """Draw time sample ``sample`` of the run; returns its geometry."""
        geo = walker_geometry(self.traj, sample)
        xs, ys, color, width = [], [], [], []
        for wheel, name in enumerate(WHEELS):
            for seg in geo["legs"][wheel]:
                xs.append(seg[:, 0])
                ys.append(seg[:, 1])
                color.append(_WHEEL_COLORS[name])
                width.append(1.6)
            rod = geo["rods"][wheel]
            xs.append(rod[:, 0])
            ys.append(rod[:, 1])
            color.append("#000000")
            width.append(4.0)
        self.legs.data = {"xs": xs, "ys": ys, "color": color, "width": width}
        cmap = colormaps[TENSION_CMAP]
        # The four cables, then the extra ones (named by their ends).
        segments = list(geo["cables"]) + list(geo["extra_cables"])
        tensions = list(geo["tension"]) + list(geo["extra_tension"])
        names = list(CABLES) + [f"{c.from_}-{c.to}" for c in self.traj.config.spine.extra_cable]
        self.cables.data = {"xs": [s[:, 0] for s in segments], "ys": [s[:, 1] for s in segments],
                            "color": [to_hex(cmap(self.norm(t))) for t in tensions],
                            "tension": [float(t) for t in tensions], "cable": names}
        self.hubs.data = {"x": geo["hubs"][:, 0], "y": geo["hubs"][:, 1]}
        cx, cz = geo["hubs"].mean(axis=0)
        L = self.traj.config.walker.L
        half_h = VIEW_WIDTH_M * self.aspect / 2
        mid = cz + (L + 0.4 - 1.0) / 2
        self.x_range.update(start=cx - VIEW_WIDTH_M / 2, end=cx + VIEW_WIDTH_M / 2)
        self.y_range.update(start=mid - half_h, end=mid + half_h)
        return geo


def _series(traj, names) -> dict[str, np.ndarray]:
    """Columns ``name_label`` (one per wheel or cable) of the run's time series, decimated to at
    most MAX_TRACE_POINTS samples, with ``time``."""
    ts = traj.timeseries
    n = ts.sizes["time"]
    stride = max(1, math.ceil(n / MAX_TRACE_POINTS))
    out = {"time": ts["time"].values[::stride]}
    for name in names:
        if name not in ts:
            continue
        var = ts[name]
        if var.ndim == 1:
            out[name] = var.values[::stride]
        else:
            for j, label in enumerate(var[var.dims[1]].values):
                out[f"{name}_{label}"] = var.values[::stride, j]
    return out


def _color(column: str, j: int) -> str:
    for cable, c in zip(CABLES, _CABLE_COLORS):
        if column.endswith("_" + cable):
            return c
    for wheel, c in _WHEEL_COLORS.items():
        if column.endswith("_" + wheel):
            return c
    return _CABLE_COLORS[j % len(_CABLE_COLORS)]


class TraceView:
    """One figure of time traces with the animation's cursor and, when a design is pinned,
    its traces overlaid dashed."""

    def __init__(self, title: str, names, x_range, width: int = 620, height: int = 170) -> None:
        self.names = tuple(names)
        self.source = ColumnDataSource({"time": []})
        self.pinned = ColumnDataSource({"time": []})
        self.figure = figure(title=title, height=height, width=width, x_range=x_range,
                             toolbar_location="right", tools="xpan,xwheel_zoom,reset",
                             x_axis_label="t [s]", name=f"sw-trace-{self.names[0]}")
        self.cursor = Span(location=0.0, dimension="height", line_color="black",
                           line_dash="dotted", line_width=1,
                           name=f"sw-cursor-{self.names[0]}")
        self.figure.add_layout(self.cursor)
        self._columns: tuple[str, ...] = ()
        self._pinned_key = None

    def show(self, traj, pinned=None) -> None:
        data = _series(traj, self.names)
        columns = tuple(c for c in data if c != "time")
        if columns != self._columns:
            self.figure.renderers = []
            for j, c in enumerate(columns):
                dash = "solid" if c.startswith("theta") or not c.startswith("gamma") else "dashed"
                self.figure.line("time", c, source=self.source, color=_color(c, j),
                                 line_width=1.4, line_dash=dash, legend_label=c)
                self.figure.line("time", c, source=self.pinned, color="#888888",
                                 line_width=1.2, line_dash="dotted")
            legend = self.figure.legend[0]
            if legend not in self.figure.right:
                self.figure.add_layout(legend, "right")  # beside the traces, not over them
            legend.click_policy = "hide"
            legend.label_text_font_size = "8pt"
            legend.spacing = 0
            legend.padding = 2
            self._columns = columns
        self.source.data = data
        # The pinned run's lines change only with the pin or the columns: an unchanged source is
        # not sent again (each change re-renders the figure in the browser).
        key = (id(pinned), columns)
        if key == self._pinned_key:
            return
        self._pinned_key = key
        if pinned is not None:
            pdata = _series(pinned, self.names)
            self.pinned.data = {c: pdata.get(c, np.full(len(pdata["time"]), np.nan))
                                for c in ("time", *columns)}
        else:
            self.pinned.data = {c: [] for c in ("time", *columns)}

    def move_cursor(self, t: float) -> None:
        self.cursor.location = t


def extra_variables(traj) -> list[str]:
    """Time-series variables not in TRACES, for the extra trace (energies, rates, and whatever a
    newer model adds, e.g. actuator strokes)."""
    shown = {n for _, names in TRACES for n in names}
    return [n for n in traj.timeseries.data_vars if n not in shown]


def new_x_range() -> Range1d:
    return Range1d(0, 1)


def trace_views(x_range) -> list[TraceView]:
    return [TraceView(title, names, x_range) for title, names in TRACES]

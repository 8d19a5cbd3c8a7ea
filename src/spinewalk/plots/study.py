"""Figures of sweeps: the paper's Fig. 4 (a 2-D sweep), the map of any 2-parameter sweep
(``spinewalk sweep --plot``) and Fig. 8 (the leg/spine mass ratio), from sweep Datasets.

Points that do not walk are never drawn at a value they do not have: the speed panels leave
them blank, the outcome panels give every outcome (and cause) its own colour, and Fig. 8 puts
them on their own row, one per stiffness, marked by outcome.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as pe  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from ..model.codes import OUTCOMES, WALKING, labels  # noqa: E402
from ..model.params import ParameterError  # noqa: E402
from .style import OUTCOME_COLORS, category_colors, contrast, param_label, unit_of  # noqa: E402

# Gait classes of Fig. 8 and their markers.
GAIT_CLASSES = {"period-1": "o", "period-2": "s", "multi-period": "^"}
# Fig. 8's bottom row: a marker per way of not walking (the colour stays the stiffness's).
FAILURE_MARKERS = {"fell": "v", "collapsed": "X", "stalled": "s", "lifted_off": "^",
                   "diverged": "*", "invalid": "P", "error": "D", "pending": "."}
DEFAULT_MAX_PERIOD = 8  # Run.max_period's default, for sweeps that do not record theirs


def _axis_label(ds, name: str) -> str:
    return param_label(name, ds[name].attrs.get("units") or None)


def _sorted(ds, *dims: str):
    """``ds`` with numeric coordinates ascending, so that cells do not overlap."""
    for d in dims:
        if np.issubdtype(ds[d].dtype, np.number):
            ds = ds.sortby(d)
    return ds


def _positions(ds, name: str, ax, which: str) -> np.ndarray:
    """Where the cells of axis ``name`` lie: its values, or 0, 1, ... with the values as tick
    labels for a categorical axis (e.g. ``cable``)."""
    values = ds[name].values
    if np.issubdtype(values.dtype, np.number):
        return values.astype(float)
    pos = np.arange(len(values), dtype=float)
    getattr(ax, f"set_{which}ticks")(pos, [str(v) for v in values])
    return pos


def walking_values(ds, var: str = "speed_mps", x: str = "kappa", y: str = "alpha"):
    """``var`` on the (y, x) grid, NaN where the point does not walk (the paper's blank cells)."""
    return ds[var].where(ds["outcome"] == WALKING).transpose(y, x)


def speed_surface(ds, ax=None, x: str = "kappa", y: str = "alpha", var: str = "speed_mps"):
    """Paper Fig. 4(a): ``var`` (walking speed) as a 3-D surface over the (x, y) grid; holes where
    the walker does not walk. Each face is coloured by the mean of its finite corners."""
    ds = _sorted(ds, x, y)
    z = walking_values(ds, var, x, y)
    fig = None
    if ax is None:
        fig = plt.figure(figsize=(6, 4.5))
        ax = fig.add_subplot(projection="3d")
    X, Y = np.meshgrid(ds[x].values, ds[y].values)
    ax.plot_surface(X, Y, z.values, cmap="viridis", rstride=1, cstride=1, linewidth=0.2,
                    edgecolor="0.3", antialiased=True)
    ax.set_xlabel(_axis_label(ds, x))
    ax.set_ylabel(_axis_label(ds, y))
    ax.set_zlabel(_axis_label(ds, var), labelpad=12)
    ax.set_title("walking speed (surface; holes: no walking)")
    return fig or ax.figure


def speed_map(ds, ax=None, x: str = "kappa", y: str = "alpha", var: str = "speed_mps",
              marks: list[tuple[str, float, float, str]] | None = None):
    """Paper Fig. 4(b): top view of ``var`` over the grid (x horizontal, y vertical as in the
    paper), cells that do not walk left blank. ``marks``: (label, x, y, matplotlib format),
    drawn hollow with a contrasting outline so that white marks show on the white legend; the
    legend sits below the axes, off the cells."""
    ds = _sorted(ds, x, y)
    z = walking_values(ds, var, x, y)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 5.5), constrained_layout=True)
    px, py = _positions(ds, x, ax, "x"), _positions(ds, y, ax, "y")
    mesh = ax.pcolormesh(px, py, np.ma.masked_invalid(z.values), shading="nearest",
                         cmap="viridis")
    if np.isfinite(z.values).any():
        ax.figure.colorbar(mesh, ax=ax, label=_axis_label(ds, var))
    else:  # no colour scale: it would span made-up values
        ax.text(0.5, 0.5, "no point walks", transform=ax.transAxes, ha="center", va="center")
    for label, mx, my, fmt in marks or []:
        line = ax.plot([mx], [my], fmt, ms=10, mfc="none", mew=2.0, label=label)[0]
        halo = contrast(line.get_color())
        line.set_path_effects([pe.Stroke(linewidth=3.6, foreground=halo), pe.Normal()])
    if marks:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=3,
                  frameon=False)
    ax.set_xlabel(_axis_label(ds, x))
    ax.set_ylabel(_axis_label(ds, y))
    ax.set_title("walking speed (top view; blank: no walking)")
    return fig or ax.figure


def outcome_categories(ds, x: str = "kappa", y: str = "alpha"):
    """(names, index grid (y, x)): each cell's outcome, with the cause for the failures."""
    ds = _sorted(ds, x, y)
    out = labels(ds["outcome"]).transpose(y, x).values.astype(str)
    cause = labels(ds["cause"]).transpose(y, x).values.astype(str)
    plain = (out == "walking") | (out == "pending")
    text = np.where(plain, out, np.char.add(np.char.add(out, ": "), cause))
    order = {name: i for i, name in enumerate(("walking", *OUTCOMES[1:], "pending"))}
    names = sorted(set(text.ravel()), key=lambda s: (order.get(s.split(":")[0], 99), s))
    index = np.vectorize(names.index)(text)
    return names, index


def outcome_map(ds, ax=None, x: str = "kappa", y: str = "alpha"):
    """The outcome of every cell of a 2-D sweep and why it failed (outcome: cause), each
    category in its own hue; the legend (with cell counts) below the axes."""
    names, index = outcome_categories(ds, x, y)
    ds = _sorted(ds, x, y)
    colors = category_colors(names)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
    px, py = _positions(ds, x, ax, "x"), _positions(ds, y, ax, "y")
    ax.pcolormesh(px, py, index, shading="nearest", cmap=ListedColormap(colors), vmin=-0.5,
                  vmax=len(names) - 0.5, edgecolors="w", linewidth=0.3)
    counts = np.bincount(index.ravel(), minlength=len(names))
    handles = [Patch(facecolor=c, edgecolor="0.4", label=f"{n} ({k} cell{'s' if k != 1 else ''})")
               for n, c, k in zip(names, colors, counts)]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7,
              ncol=1, frameon=False)
    ax.set_xlabel(_axis_label(ds, x))
    ax.set_ylabel(_axis_label(ds, y))
    ax.set_title("outcome of every cell (failures: outcome: cause)")
    return fig or ax.figure


def _save(fig, path, dpi: int = 120):
    if path is not None:
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
    return fig


def fig4(ds, path: str | Path | None = None, x: str = "kappa", y: str = "alpha",
         marks: list[tuple[str, float, float, str]] | None = None):
    """Paper Fig. 4 for a 2-D sweep: (a) speed surface, (b) top view, (c) outcome map."""
    fig = plt.figure(figsize=(19, 7.5), constrained_layout=True)
    grid = fig.add_gridspec(1, 3, width_ratios=[1.2, 1, 1])
    surface = fig.add_subplot(grid[0], projection="3d")
    speed_surface(ds, surface, x, y)
    surface.set_box_aspect(None, zoom=0.85)  # room for the z label beside the next panel
    speed_map(ds, fig.add_subplot(grid[1]), x, y, marks=marks)
    outcome_map(ds, fig.add_subplot(grid[2]), x, y)
    return _save(fig, path)


def map_axes(sizes: Mapping[str, int]) -> tuple[str, str]:
    """(y, x): the two axes of a sweep that have more than one value (the first one vertical,
    as alpha in Fig. 4); ParameterError unless there are exactly two."""
    varying = [name for name, n in sizes.items() if n > 1]
    if len(varying) != 2:
        shown = ", ".join(f"{k} ({n} value{'s' if n != 1 else ''})" for k, n in sizes.items())
        raise ParameterError(f"a sweep map needs exactly 2 axes with more than one value; this "
                             f"sweep has {len(varying)} ({shown or 'no axes'})")
    return varying[0], varying[1]


def sweep_map(ds, path: str | Path | None = None):
    """The Fig. 4-style map of any 2-parameter sweep: the walking speed of every walking cell
    and the outcome (with its cause) of every cell. Axes with one value are fixed parameters
    (named in the title); ParameterError unless exactly two axes vary."""
    dims = list(ds["outcome"].dims)
    y, x = map_axes({d: int(ds.sizes[d]) for d in dims})
    fixed = [d for d in dims if d not in (x, y)]
    title = "spinewalk sweep over " + " x ".join(f"{d} ({ds.sizes[d]})" for d in (y, x))
    if fixed:
        title += "; " + ", ".join(f"{d} = {ds[d].values[0]}" for d in fixed)
        ds = ds.isel({d: 0 for d in fixed})
    left = int((ds["outcome"].values < 0).sum())
    if left:
        title += f"; {left} point{'s' if left != 1 else ''} pending (white)"
    fig = plt.figure(figsize=(13, 7), constrained_layout=True)
    grid = fig.add_gridspec(1, 2)
    speed_map(ds, fig.add_subplot(grid[0]), x, y)
    outcome_map(ds, fig.add_subplot(grid[1]), x, y)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


# ---- Fig. 8: the leg/spine mass ratio -----------------------------------------------------------


def gait_class(outcome_code: int, period: int) -> str:
    """Fig. 8's classes: period-1, period-2, multi-period (no period up to max_period, or >= 3),
    or not walking."""
    if outcome_code != WALKING:
        return "not walking"
    if period in (1, 2):
        return f"period-{period}"
    return "multi-period"


def _max_period(ds) -> int:
    """The sweep's max_period (the largest gait period looked for)."""
    try:
        return int(json.loads(ds.attrs["spinewalk_sweep"])["base"]["max_period"])
    except (KeyError, TypeError, ValueError):
        return DEFAULT_MAX_PERIOD


def runs_of(classes: np.ndarray) -> list[slice]:
    """Maximal runs of consecutive walking points of one gait class: the pieces a line may
    join (it breaks where the class changes and at every point that does not walk)."""
    pieces, start = [], 0
    for i in range(1, len(classes) + 1):
        if i == len(classes) or classes[i] != classes[start]:
            if classes[start] != "not walking":
                pieces.append(slice(start, i))
            start = i
    return pieces


def mass_ratio_figure(ds, path: str | Path | None = None, ratio: str = "ratio", hue: str = "k"):
    """Paper Fig. 8: speed, step period and gait period against the leg/spine mass ratio, one
    colour per ``hue`` value (cable stiffness); markers tell period-1, period-2 and
    multi-period gaits apart and lines join only neighbours of one class. Points that do not
    walk have no speed or period: they are marked, by outcome, on a row of their own per
    ``hue`` value in the bottom panel. ``ds[ratio]`` is a coordinate along one dim."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 11), sharex=True, constrained_layout=True,
                             gridspec_kw={"height_ratios": [3, 3, 3, 1.6]})
    speed_ax, period_ax, gait_ax, fail_ax = axes
    max_period = _max_period(ds)
    seen_fail: set[str] = set()
    hue_values = ds[hue].values
    unit = unit_of(hue)
    hue_text = [f"{hue} = {v:g}" + (f" {unit}" if unit and unit != "-" else "") for v in hue_values]
    for j, value in enumerate(hue_values):
        row = ds.sel({hue: value}).sortby(ratio)
        r = row[ratio].values
        color = f"C{j}"
        outcome = row["outcome"].values
        period = row["gait_period"].values
        classes = np.array([gait_class(o, p) for o, p in zip(outcome, period)])
        gait_row = np.where(period > 0, period, max_period + 1).astype(float)
        series = (row["speed_mps"].values, row["step_period_s"].values, gait_row)
        for ax, values in zip(axes[:3], series):
            for piece in runs_of(classes):
                ax.plot(r[piece], values[piece], "-", marker=GAIT_CLASSES[classes[piece][0]],
                        color=color, lw=1, ms=5)
        walking = classes != "not walking"
        fail_ax.plot(r[walking], np.full(walking.sum(), j), "|", color="0.6", ms=6)
        names = labels(row["outcome"]).values.astype(str)
        for name, marker in FAILURE_MARKERS.items():
            mask = names == name
            if mask.any():
                seen_fail.add(name)
                fail_ax.plot(r[mask], np.full(mask.sum(), j), marker, color=color, ms=7,
                             ls="none")
    hue_handles = [Line2D([], [], color=f"C{j}", lw=2, label=text)
                   for j, text in enumerate(hue_text)]
    speed_ax.legend(handles=hue_handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    gait_handles = [Line2D([], [], color="k", marker=m, ls="-", lw=1, label=c)
                    for c, m in GAIT_CLASSES.items()]
    period_ax.legend(handles=gait_handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                     fontsize=8, title="gait (line: same class)", title_fontsize=8)
    fail_handles = [Line2D([], [], color="0.6", marker="|", ls="none", label="walking")]
    fail_handles += [Line2D([], [], color="k", marker=m, ls="none", label=n)
                     for n, m in FAILURE_MARKERS.items() if n in seen_fail]
    fail_ax.legend(handles=fail_handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                   fontsize=8, title="outcome", title_fontsize=8)
    speed_ax.set_ylabel("speed [m/s]")
    period_ax.set_ylabel("step period [s]")
    gait_ax.set_ylabel("gait period [steps]")
    gait_ax.set_yticks(range(1, max_period + 2),
                       [str(i) for i in range(1, max_period + 1)] + [f"none up to {max_period}"])
    gait_ax.set_ylim(0.5, max_period + 1.5)
    fail_ax.set_yticks(range(len(hue_values)), hue_text, fontsize=8)
    fail_ax.set_ylim(-0.6, len(hue_values) - 0.4)
    fail_ax.set_title("points that do not walk (no speed, no period), by outcome", fontsize=9)
    fail_ax.set_xlabel(r"leg/spine mass ratio $m / m_l$ [-]")
    speed_ax.set_title("walking against the leg/spine mass ratio")
    return _save(fig, path)


__all__ = ["GAIT_CLASSES", "OUTCOME_COLORS", "fig4", "gait_class", "map_axes",
           "mass_ratio_figure", "outcome_categories", "outcome_map", "runs_of", "speed_map",
           "speed_surface", "sweep_map", "walking_values"]

"""Figures: the paper's Fig. 5 and Fig. 6 for one run, from its Trajectory.

Each function draws on matplotlib Axes it creates (or is given), returns the Figure, and draws
exactly the arrays it is handed, so tests can check the plotted data.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..model.geometry import CABLES  # noqa: E402

CABLE_LABELS = {"top": "top $T_f$-$T_r$", "front_side": "front side $T_r$-$A_f$",
                "bottom": "bottom $A_f$-$A_r$", "rear_side": "rear side $A_r$-$T_f$"}


def _last(ds, seconds: float):
    t = ds["time"].values
    if len(t) == 0:
        return ds
    return ds.sel(time=slice(t[-1] - seconds, None))


def phase_plane(traj, ax=None, seconds: float | None = None):
    """Paper Fig. 5: front wheel and upper body in their phase planes over the steady state.

    ``seconds``: how much of the end of the run to draw (default: the last 10 front steps).
    """
    ds = traj.timeseries
    if seconds is None:
        period = traj.measures["step_period_s"] or 0.5
        seconds = 10 * period
    part = _last(ds, seconds)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(part["theta"].sel(wheel="front"), part["dtheta"].sel(wheel="front"), ".", ms=2,
            label=r"wheel $\theta_f$")
    ax.plot(part["gamma"].sel(wheel="front"), part["dgamma"].sel(wheel="front"), ".", ms=2,
            label=r"upper body $\gamma_f$")
    ax.set_xlabel("angle [rad]")
    ax.set_ylabel("rate [rad/s]")
    ax.set_title("steady-state phase plane (front half)")
    ax.legend(loc="best", fontsize=8)
    return fig or ax.figure


def tensions(traj, ax=None, seconds: float = 3.0):
    """Paper Fig. 6(a)/7(a): the four cable tensions over the last ``seconds``."""
    part = _last(traj.timeseries, seconds)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3))
    for cable in CABLES:
        ax.plot(part["time"], part["tension"].sel(cable=cable), lw=1, label=CABLE_LABELS[cable])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tension [N]")
    ax.legend(loc="best", fontsize=7, ncol=2)
    return fig or ax.figure


def angles(traj, ax=None, seconds: float = 3.0):
    """Paper Fig. 6(b)/7(b): theta_f and gamma_f over the last ``seconds``."""
    part = _last(traj.timeseries, seconds)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(part["time"], part["theta"].sel(wheel="front"), lw=1, label=r"$\theta_f$")
    ax.plot(part["time"], part["gamma"].sel(wheel="front"), lw=1, label=r"$\gamma_f$")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [rad]")
    ax.legend(loc="best", fontsize=8)
    return fig or ax.figure


def trajectory_figure(traj, path: str | Path | None = None, seconds: float = 3.0):
    """Fig. 5 and Fig. 6 of the paper for one run: phase plane, tensions and angles."""
    fig = plt.figure(figsize=(11, 6.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=[1, 1.4])
    phase_plane(traj, fig.add_subplot(grid[:, 0]))
    tensions(traj, fig.add_subplot(grid[0, 1]), seconds)
    angles(traj, fig.add_subplot(grid[1, 1]), seconds)
    s = traj.summary()
    c = traj.config
    speed = "n/a" if s["speed_mps"] is None else f"{s['speed_mps']:.4f} m/s"
    fig.suptitle(f"alpha = {c.spine.alpha:g} deg, kappa = {c.spine.kappa:g}, k = {c.spine.k:g} "
                 f"N/m, c = {c.spine.c:g} N s/m: {s['outcome']} at t = {s['t_end_s']:.3f} s, "
                 f"speed {speed}, gait period {s['gait_period'] or 'none'}", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig


# ---- studies: Fig. 4 (a 2-D sweep), the outcome map and Fig. 8 (mass ratio), from sweep Datasets

OUTCOME_COLORS = {"walking": "#4c9a2a", "fell": "#d62728", "collapsed": "#ff7f0e",
                  "stalled": "#1f77b4", "lifted_off": "#9467bd", "diverged": "#7f7f7f",
                  "invalid": "#bcbd22", "error": "#17becf", "pending": "#ffffff"}
# Gait classes of Fig. 8: marker and label.
GAIT_CLASSES = {"period-1": "o", "period-2": "s", "multi-period": "^"}


def _is_walking(ds):
    from ..studies.sweep import OUTCOMES

    return ds["outcome"] == OUTCOMES.index("walking")


def walking_values(ds, var: str = "speed_mps", x: str = "kappa", y: str = "alpha"):
    """``var`` on the (y, x) grid, NaN where the point does not walk (the paper's blank cells)."""
    return ds[var].where(_is_walking(ds)).transpose(y, x)


def speed_surface(ds, ax=None, x: str = "kappa", y: str = "alpha", var: str = "speed_mps"):
    """Paper Fig. 4(a): ``var`` (walking speed) as a 3-D surface over the (x, y) grid; holes where
    the walker does not walk. Each face is coloured by the mean of its finite corners."""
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
    ax.set_zlabel(_axis_label(ds, var))
    ax.set_title("walking speed (surface)")
    return fig or ax.figure


def _axis_label(ds, name: str) -> str:
    units = ds[name].attrs.get("units")
    special = {"alpha": r"$\alpha$ [deg]", "kappa": r"$\kappa = d/L$", "speed_mps": "speed [m/s]",
               "k": "k [N/m]", "m_l": r"$m_l$ [kg]"}
    return special.get(name, f"{name} [{units}]" if units else name)


def speed_map(ds, ax=None, x: str = "kappa", y: str = "alpha", var: str = "speed_mps",
              marks: list[tuple[str, float, float, str]] | None = None):
    """Paper Fig. 4(b): top view of ``var`` over the grid (x horizontal, y vertical as in the
    paper), cells that do not walk left blank. ``marks``: (label, x, y, matplotlib format)."""
    z = walking_values(ds, var, x, y)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4.5))
    mesh = ax.pcolormesh(ds[x].values, ds[y].values, np.ma.masked_invalid(z.values),
                         shading="nearest", cmap="viridis")
    ax.figure.colorbar(mesh, ax=ax, label=_axis_label(ds, var))
    for label, mx, my, fmt in marks or []:
        ax.plot([mx], [my], fmt, ms=9, mfc="none", mew=1.6, label=label)
    if marks:
        ax.legend(loc="lower left", fontsize=7, framealpha=0.85)
    ax.set_xlabel(_axis_label(ds, x))
    ax.set_ylabel(_axis_label(ds, y))
    ax.set_title("walking speed (top view; blank: no walking)")
    return fig or ax.figure


def outcome_categories(ds, x: str = "kappa", y: str = "alpha"):
    """(names, index grid (y, x)): each cell's outcome, with the cause for the failures."""
    from ..studies.sweep import labels

    out = labels(ds["outcome"]).transpose(y, x).values
    cause = labels(ds["cause"]).transpose(y, x).values
    text = np.where(out == "walking", "walking", np.char.add(np.char.add(
        out.astype(str), ": "), cause.astype(str)))
    names = sorted(set(text.ravel()), key=lambda s: (s != "walking", s))
    index = np.vectorize(names.index)(text)
    return names, index


def outcome_map(ds, ax=None, x: str = "kappa", y: str = "alpha"):
    """The outcome of every cell of a 2-D sweep, and why it failed (outcome: cause)."""
    from matplotlib.colors import ListedColormap, to_rgb
    from matplotlib.patches import Patch

    names, index = outcome_categories(ds, x, y)
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4.5))
    # Causes of one outcome share its colour, in lighter and darker shades.
    colors, seen = [], {}
    for name in names:
        outcome = name.split(":")[0]
        n = seen[outcome] = seen.get(outcome, -1) + 1
        mix = (0.0, 0.45, -0.35, 0.7, -0.55, 0.85)[n % 6]
        rgb = np.array(to_rgb(OUTCOME_COLORS.get(outcome, "#000000")))
        colors.append(rgb + mix * (1 - rgb) if mix >= 0 else rgb * (1 + mix))
    ax.pcolormesh(ds[x].values, ds[y].values, index, shading="nearest",
                         cmap=ListedColormap(colors), vmin=-0.5, vmax=len(names) - 0.5,
                         edgecolors="w", linewidth=0.3)
    counts = np.bincount(index.ravel(), minlength=len(names))
    handles = [Patch(color=c, label=f"{n} ({k} cell{'s' if k != 1 else ''})")
               for n, c, k in zip(names, colors, counts)]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7,
              ncol=1, frameon=False)
    ax.set_xlabel(_axis_label(ds, x))
    ax.set_ylabel(_axis_label(ds, y))
    ax.set_title("outcome of every cell")
    return fig or ax.figure


def fig4(ds, path: str | Path | None = None, x: str = "kappa", y: str = "alpha",
         marks: list[tuple[str, float, float, str]] | None = None):
    """Paper Fig. 4 for a 2-D sweep: (a) speed surface, (b) top view, (c) outcome map."""
    fig = plt.figure(figsize=(18, 6.5), constrained_layout=True)
    grid = fig.add_gridspec(1, 3, width_ratios=[1.2, 1, 1])
    surface = fig.add_subplot(grid[0], projection="3d")
    speed_surface(ds, surface, x, y)
    surface.set_box_aspect(None, zoom=0.85)  # room for the z label beside the next panel
    speed_map(ds, fig.add_subplot(grid[1]), x, y, marks=marks)
    outcome_map(ds, fig.add_subplot(grid[2]), x, y)
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


def gait_class(outcome_code: int, period: int) -> str:
    """Fig. 8's classes: period-1, period-2, multi-period (no period up to max_period, or >= 3),
    or not walking."""
    from ..studies.sweep import OUTCOMES

    if outcome_code != OUTCOMES.index("walking"):
        return "not walking"
    if period in (1, 2):
        return f"period-{period}"
    return "multi-period"


def _max_period(ds) -> int:
    """The sweep's max_period (the largest gait period looked for), 8 by default."""
    import json

    try:
        return int(json.loads(ds.attrs["spinewalk_sweep"])["base"]["max_period"])
    except (KeyError, TypeError, ValueError):
        return 8


def mass_ratio_figure(ds, path: str | Path | None = None, ratio: str = "ratio", hue: str = "k"):
    """Paper Fig. 8: speed, step period and gait period against the leg/spine mass ratio, one
    line per ``hue`` value (cable stiffness); markers tell period-1, period-2 and multi-period
    gaits apart; x marks points that do not walk. ``ds[ratio]`` is a coordinate along one dim."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 9), sharex=True, constrained_layout=True)
    max_period = _max_period(ds)
    for j, value in enumerate(ds[hue].values):
        row = ds.sel({hue: value}).sortby(ratio)
        r = row[ratio].values
        color = f"C{j}"
        walking = (_is_walking(row)).values
        classes = np.array([gait_class(o, p) for o, p in
                            zip(row["outcome"].values, row["gait_period"].values)])
        n = np.where(row["gait_period"].values > 0, row["gait_period"].values, max_period + 1)
        series = (np.where(walking, row["speed_mps"].values, np.nan),
                  np.where(walking, row["step_period_s"].values, np.nan),
                  np.where(walking, n, np.nan).astype(float))
        for ax, values in zip(axes, series):
            ax.plot(r, values, "-", color=color, lw=1, label=f"{hue} = {value:g}")
            for cls, marker in GAIT_CLASSES.items():
                mask = classes == cls
                if mask.any():
                    ax.plot(r[mask], values[mask], marker, color=color, ls="none", ms=5)
            if (~walking).any():
                # Not walking: at the foot of the speed and period panels, at its own row (0) of
                # the gait panel, where a value would read as a gait period.
                floor = np.nanmin(values) if np.isfinite(values).any() else 0.0
                if ax is axes[2]:
                    floor = 0.0
                ax.plot(r[~walking], np.full((~walking).sum(), floor), "x", color=color, ms=5)
    from matplotlib.lines import Line2D

    legend = [Line2D([], [], color="k", marker=m, ls="none", label=c)
              for c, m in GAIT_CLASSES.items()]
    legend.append(Line2D([], [], color="k", marker="x", ls="none", label="not walking"))
    axes[0].legend(loc="best", fontsize=7, ncol=2)
    axes[1].legend(handles=legend, loc="best", fontsize=7)
    axes[0].set_ylabel("speed [m/s]")
    axes[1].set_ylabel("step period [s]")
    axes[2].set_ylabel("gait period [steps]")
    axes[2].set_yticks(range(0, max_period + 2),
                       ["not walking"] + [str(i) for i in range(1, max_period + 1)] + ["none"])
    axes[2].set_xlabel(r"leg/spine mass ratio $m / m_l$")
    axes[0].set_title("walking against the leg/spine mass ratio")
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


# ---- gait analysis: multipliers, bifurcation diagrams, basins, spine modes and resonance ------

BIFURCATION_MARKERS = {"fold": ("s", "fold (+1)"), "period_doubling": ("^", "period doubling (-1)"),
                       "neimark_sacker": ("D", "Neimark-Sacker"),
                       "branch_point": ("P", "branch point"), "border": ("|", "section border"),
                       "border_collision": ("X", "border collision")}


def _save(fig, path):
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig


def multipliers_figure(cycle, path: str | Path | None = None, ax=None):
    """The Floquet multipliers of a LimitCycle in the complex plane, with the unit circle;
    structurally neutral ones hollow."""
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.5, 4.5))
    t = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.5", lw=1)
    mu = cycle.multipliers
    neutral = cycle.neutral
    ax.plot(mu[~neutral].real, mu[~neutral].imag, "o", color="C0", label="multipliers")
    if neutral.any():
        ax.plot(mu[neutral].real, mu[neutral].imag, "o", mfc="none", color="C1",
                label="structurally neutral")
    lim = max(1.1, float(np.max(np.abs(mu))) * 1.1)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.axvline(0, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.set_title(f"period-{cycle.period} cycle, {'stable' if cycle.stable else 'unstable'}: "
                 f"|mu|max = {cycle.spectral_radius:.3f}", fontsize=9)
    ax.legend(loc="lower left", fontsize=7)
    return _save(fig or ax.figure, path)


def bifurcation_diagram(branches, brute=None, coordinate: str = "dtheta_f", ax=None,
                        path: str | Path | None = None):
    """Brute-force section values (dots, paper Fig. 8 style) with continued branches over them:
    stable solid, unstable dashed, every state of a period-n cycle drawn, bifurcations marked.
    Section borders break the lines (the section coordinates jump there)."""
    from ..analysis.gait import SECTION_COORDS

    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4.5))
    param = None
    if brute is not None:
        x, y = brute.coordinate(coordinate)
        ax.plot(x, y, ".", color="0.35", ms=2.5, label="brute force (last steps)")
        param = brute.param
    j = SECTION_COORDS.index(coordinate)
    for n, branch in enumerate(branches):
        param = branch.param
        color = f"C{n % 10}"
        values = np.asarray(branch.values)
        stable = branch.stable
        ys = np.array([o[:, j] for o in branch.orbits])  # (points, period)
        cuts = sorted(set(branch.segments) | {len(branch)})
        for a, b in zip(cuts[:-1], cuts[1:]):
            for i in range(a, b - 1):
                style = "-" if stable[i] and stable[i + 1] else "--"
                for k in range(ys.shape[1]):
                    ax.plot(values[i:i + 2], ys[i:i + 2, k], style, color=color, lw=1.4)
        ax.plot([], [], "-", color=color, label=f"period-{branch.period} branch (stable)")
        ax.plot([], [], "--", color=color, label=f"period-{branch.period} branch (unstable)")
        for bif in branch.bifurcations:
            marker, _ = BIFURCATION_MARKERS.get(bif.kind, ("o", bif.kind))
            ax.plot([bif.value], [bif.fixed_point[j]], marker, color="k", ms=7, mfc="none")
    from matplotlib.lines import Line2D

    kinds = {b.kind for br in branches for b in br.bifurcations}
    handles, labels = ax.get_legend_handles_labels()
    for kind in kinds:
        marker, label = BIFURCATION_MARKERS.get(kind, ("o", kind))
        handles.append(Line2D([], [], marker=marker, color="k", mfc="none", ls="none"))
        labels.append(label)
    ax.legend(handles, labels, loc="best", fontsize=7)
    ax.set_xlabel(param or "parameter")
    ax.set_ylabel(f"{coordinate} after the front touchdown")
    ax.set_title("bifurcation diagram", fontsize=10)
    return _save(fig or ax.figure, path)


def basin_figure(basin, path: str | Path | None = None, ax=None):
    """The basin picture: which class (attractor or outcome) each start reaches."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    from ..analysis.basins import AXES

    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 5))
    colors = []
    n_cycle = 0
    for c in basin.classes:
        if c.kind == "cycle":
            colors.append(plt.get_cmap("tab10")(n_cycle % 10))
            n_cycle += 1
        else:
            colors.append(OUTCOME_COLORS.get(c.kind, "#dddddd"))
    cmap = ListedColormap(colors or ["#ffffff"])
    norm = BoundaryNorm(np.arange(len(colors) + 1) - 0.5, max(len(colors), 1))
    x, y = basin.x_values, basin.y_values

    def edges(v):
        if len(v) == 1:
            return np.array([v[0] - 0.5, v[0] + 0.5])
        mid = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])

    ax.pcolormesh(edges(x), edges(y), basin.labels, cmap=cmap, norm=norm, shading="flat")
    ax.legend(handles=[Patch(color=col, label=f"{c.name} ({c.count})")
                       for col, c in zip(colors, basin.classes)],
              loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=2)
    ax.set_xlabel(AXES.get(basin.x_name, basin.x_name))
    ax.set_ylabel(AXES.get(basin.y_name, basin.y_name))
    ax.set_title("basins of attraction (start: Eq. 22 with these set)", fontsize=10)
    if fig is not None:
        fig.tight_layout()
    return _save(fig or ax.figure, path)


def modes_figure(modes, step_frequency_hz: float | None = None,
                 path: str | Path | None = None):
    """Mode shapes (bars per degree of freedom) with their frequencies and, if given, their
    ratio to the gait's step frequency."""
    n = len(modes.omega2)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n, 3.2), sharey=True, squeeze=False)
    f = modes.frequencies_hz
    for j, ax in enumerate(axes[0]):
        ax.bar(range(len(modes.dofs)), modes.shape(j), color="C0")
        ax.set_xticks(range(len(modes.dofs)), modes.dofs, rotation=45, fontsize=8)
        ax.axhline(0, color="0.5", lw=0.8)
        if np.isnan(f[j]):
            title = "unstable"
        else:
            title = f"{f[j]:.3g} Hz"
            if step_frequency_hz and f[j] > 0:
                title += f" = {f[j] / step_frequency_hz:.2f} x step"
        ax.set_title(title, fontsize=9)
    axes[0][0].set_ylabel("mode shape")
    fig.suptitle(f"modes about the rest shape ({', '.join(modes.dofs)}; gravity "
                 f"{'in' if modes.gravity else 'left out'})", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def resonance_figure(study, path: str | Path | None = None):
    """Speed against the frequency ratio (mode / step frequency) over an alpha x kappa study:
    the lowest wheel+spine mode and the spine's own lowest mode, integer ratios marked."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    speed = study["speed_mps"].values.ravel()
    kappa = np.broadcast_to(study["kappa"].values[None, :], study["speed_mps"].shape).ravel()
    panels = [("ratio", {"mode": 1}, "lowest wheel+spine mode / step frequency"),
              ("spine_ratio", {"spine_mode": 1}, "spine's lowest mode (rods only) / step freq."),
              ("mode_frequency_hz", {"mode": 1}, "lowest wheel+spine mode [Hz]")]
    for ax, (var, sel, label) in zip(axes, panels):
        r = study[var].sel(**sel).values.ravel()
        ok = np.isfinite(r) & np.isfinite(speed)
        sc = ax.scatter(r[ok], speed[ok], c=kappa[ok], s=10, cmap="viridis")
        if "ratio" in var and ok.any():
            for k in range(1, int(np.nanmax(r[ok])) + 1):
                ax.axvline(k, color="0.7", lw=0.8, ls=":")
        ax.set_xlabel(label)
        ax.set_ylabel("speed [m/s]")
    fig.colorbar(sc, ax=axes[-1], label="kappa")
    fig.suptitle("does spine resonance predict speed? (alpha x kappa study)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)

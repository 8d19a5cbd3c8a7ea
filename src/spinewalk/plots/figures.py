"""Figures: the gait-analysis figures (multipliers, bifurcation diagrams, basins, spine modes,
resonance) and, re-exported for existing callers, the figures of one run
(:mod:`spinewalk.plots.trajectory`) and of sweeps (:mod:`spinewalk.plots.study`).

Each function draws on matplotlib Axes it creates (or is given), returns the Figure, and draws
exactly the arrays it is handed, so tests can check the plotted data.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .study import (  # noqa: E402
    GAIT_CLASSES,
    fig4,
    gait_class,
    map_axes,
    mass_ratio_figure,
    outcome_categories,
    outcome_map,
    speed_map,
    speed_surface,
    sweep_map,
    walking_values,
)
from .style import OUTCOME_COLORS, param_label  # noqa: E402
from .trajectory import CABLE_LABELS, angles, phase_plane, tensions, trajectory_figure  # noqa: E402

# ---- gait analysis: multipliers, bifurcation diagrams, basins, spine modes and resonance ------

BIFURCATION_MARKERS = {"fold": ("s", "fold (+1)"), "period_doubling": ("^", "period doubling (-1)"),
                       "neimark_sacker": ("D", "Neimark-Sacker"),
                       "branch_point": ("P", "branch point"), "border": ("|", "section border"),
                       "border_collision": ("X", "border collision")}


# Units of the section coordinates (analysis.gait.SECTION_COORDS, which tests/test_figures.py
# checks these against): angles, then rates.
SECTION_UNITS = {"theta_r": "rad", "gamma_r": "rad", "gamma_f": "rad", "dtheta_r": "rad/s",
                 "dgamma_r": "rad/s", "dtheta_f": "rad/s", "dgamma_f": "rad/s"}


def _save(fig, path):
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig


def multipliers_figure(cycle, path: str | Path | None = None, ax=None, closed=None):
    """The Floquet multipliers of a LimitCycle in the complex plane, with the unit circle;
    structurally neutral ones hollow. ``closed``: a closed loop's cycle under a feedback law
    (``spinewalk.control``'s ClosedLoop, as ``spinewalk gait --feedback`` builds), whose
    multipliers are drawn over the open loop's as crosses (the artist with gid
    ``closed_loop``)."""
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.5, 4.5))
    t = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.5", lw=1, label=r"unit circle $|\mu| = 1$")
    mu = cycle.multipliers
    neutral = cycle.neutral
    ax.plot(mu[~neutral].real, mu[~neutral].imag, "o", color="C0",
            label="multipliers" if closed is None else "open loop")
    if neutral.any():
        ax.plot(mu[neutral].real, mu[neutral].imag, "o", mfc="none", color="C1",
                label="structurally neutral")
    radius = float(np.max(np.abs(mu)))
    title = (f"period-{cycle.period} cycle, {'stable' if cycle.stable else 'unstable'}: "
             f"|mu|max = {cycle.spectral_radius:.3f}")
    if closed is not None:
        lam = np.asarray(closed.multipliers)
        ax.plot(lam.real, lam.imag, "x", color="C3", ms=8, mew=1.6, label="closed loop",
                gid="closed_loop")
        radius = max(radius, float(np.max(np.abs(lam))))
        title = (f"open loop |mu|max = {cycle.spectral_radius:.3f}, closed loop "
                 f"{closed.spectral_radius:.3f} ({'stable' if closed.stable else 'unstable'})")
    lim = max(1.1, radius * 1.1)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.axvline(0, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel(r"Re $\mu$ [-]")
    ax.set_ylabel(r"Im $\mu$ [-]")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7, ncol=2, frameon=False)
    if fig is not None:
        fig.tight_layout()
    return _save(fig or ax.figure, path)


def bifurcation_diagram(branches, brute=None, coordinate: str = "dtheta_f", ax=None,
                        path: str | Path | None = None):
    """Brute-force section values (dots, paper Fig. 8 style) with continued branches over them:
    stable solid, unstable dashed, every state of a period-n cycle drawn, bifurcations marked.
    Section borders break the lines (the section coordinates jump there)."""
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    param = None
    if brute is not None:
        x, y = brute.coordinate(coordinate)
        ax.plot(x, y, ".", color="0.35", ms=2.5, label="brute force (last steps)")
        param = brute.param
    if coordinate not in SECTION_UNITS:
        raise ValueError(f"'{coordinate}' is not a section coordinate ({', '.join(SECTION_UNITS)})")
    for n, branch in enumerate(branches):
        param = branch.param
        color = f"C{n % 10}"
        values = np.asarray(branch.values)
        stable = branch.stable
        ys = branch.coordinate(coordinate)  # (points, period)
        # A cycle on which a stance foot would be pulled up (normal force < 0) is outside the
        # pinned-foot model: drawn pale, not as a gait.
        lifted = np.asarray(branch.min_normal_forces, dtype=float) < 0
        if lifted.shape != (len(branch),):  # (a branch made without them)
            lifted = np.zeros(len(branch), dtype=bool)
        cuts = sorted(set(branch.segments) | {len(branch)})
        for a, b in zip(cuts[:-1], cuts[1:]):
            for i in range(a, b - 1):
                style = "-" if stable[i] and stable[i + 1] else "--"
                shade = "0.75" if lifted[i] or lifted[i + 1] else color
                for k in range(ys.shape[1]):
                    ax.plot(values[i:i + 2], ys[i:i + 2, k], style, color=shade, lw=1.4)
        ax.plot([], [], "-", color=color, label=f"period-{branch.period} branch (stable)")
        if not np.all(stable):
            ax.plot([], [], "--", color=color, label=f"period-{branch.period} branch (unstable)")
        if lifted.any():
            ax.plot([], [], "-", color="0.75", label="a stance foot lifts off (normal force "
                                                     "< 0): outside the model")
        for bif in branch.bifurcations:
            marker, _ = BIFURCATION_MARKERS.get(bif.kind, ("o", bif.kind))
            ax.plot([bif.value], [bif.coordinate(coordinate)], marker, color="k", ms=7, mfc="none")
    from matplotlib.lines import Line2D

    kinds = {b.kind for br in branches for b in br.bifurcations}
    handles, labels = ax.get_legend_handles_labels()
    for kind in kinds:
        marker, label = BIFURCATION_MARKERS.get(kind, ("o", kind))
        handles.append(Line2D([], [], marker=marker, color="k", mfc="none", ls="none"))
        labels.append(label)
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    ax.set_xlabel(param_label(param) if param else "parameter")
    ax.set_ylabel(f"{coordinate} after the front touchdown [{SECTION_UNITS[coordinate]}]")
    ax.set_title("bifurcation diagram", fontsize=10)
    return _save(fig or ax.figure, path)


def basin_figure(basin, path: str | Path | None = None, ax=None):
    """The basin picture: which class (attractor or outcome) each start reaches."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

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
    ax.set_xlabel(basin.x_label)
    ax.set_ylabel(basin.y_label)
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
    axes[0][0].set_ylabel("mode shape [rad/rad] (largest = +1)")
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
    panels = [(v, sel, label if "[" in label else label + " [-]") for v, sel, label in panels]
    for ax, (var, sel, label) in zip(axes, panels):
        r = study[var].sel(**sel).values.ravel()
        ok = np.isfinite(r) & np.isfinite(speed)
        sc = ax.scatter(r[ok], speed[ok], c=kappa[ok], s=10, cmap="viridis")
        if "ratio" in var and ok.any():
            for k in range(1, int(np.nanmax(r[ok])) + 1):
                ax.axvline(k, color="0.7", lw=0.8, ls=":")
        ax.set_xlabel(label)
        ax.set_ylabel("speed [m/s]")
    fig.colorbar(sc, ax=axes[-1], label=param_label("kappa"))
    fig.suptitle("does spine resonance predict speed? (alpha x kappa study)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


__all__ = ["BIFURCATION_MARKERS", "CABLE_LABELS", "GAIT_CLASSES", "OUTCOME_COLORS", "angles",
           "basin_figure", "bifurcation_diagram", "fig4", "gait_class", "map_axes",
           "mass_ratio_figure", "modes_figure", "multipliers_figure", "outcome_categories",
           "outcome_map", "phase_plane", "resonance_figure", "speed_map", "speed_surface",
           "sweep_map", "tensions", "trajectory_figure", "walking_values"]

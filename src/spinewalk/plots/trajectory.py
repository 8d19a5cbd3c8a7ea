"""Figures of one run: the paper's Fig. 5 (phase planes) and Fig. 6 / 7 (tensions, angles).

Each function draws on matplotlib Axes it creates (or is given), returns the Figure, and draws
exactly the arrays it is handed, so tests can check the plotted data. A run without a time
series (``output_rate = 0``) is refused with a ParameterError rather than drawn as empty axes;
a failed run is titled by how and when it ended, never as a steady state.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..model.geometry import CABLES  # noqa: E402
from ..model.outcomes import Outcome  # noqa: E402
from .animation import walker_snapshot  # noqa: E402
from .style import ending, require_timeseries  # noqa: E402

CABLE_LABELS = {"top": "top $T_f$-$T_r$", "front_side": "front side $T_r$-$A_f$",
                "bottom": "bottom $A_f$-$A_r$", "rear_side": "rear side $A_r$-$T_f$"}
# How a failed run ended, for titles ("phase plane up to collapse at t = 3.21 s").
PHASE_STEPS = 10  # the phase plane of a walking run shows its last 10 front steps
NO_PERIOD_WINDOW_S = 5.0  # ... or, without a step period, its last 5 s


def _last(ds, seconds: float):
    t = ds["time"].values
    return ds.sel(time=slice(t[-1] - seconds, None))


def _new_axes(ax, n: int, figsize):
    if ax is not None:
        return None, ax
    fig, axes = plt.subplots(1, n, figsize=figsize, constrained_layout=True, squeeze=False)
    return fig, axes[0] if n > 1 else axes[0][0]


def phase_plane(traj, axes=None, seconds: float | None = None):
    """Paper Fig. 5: the front wheel (theta_f) and the front rod (gamma_f) in their own phase
    planes, each on its own scale (gamma_f swings far less than theta_f).

    ``axes``: two Axes (default: a new figure). ``seconds``: how much of the end of the run to
    draw (default: the last 10 front steps of a walking run; a failed run is drawn up to its
    end and titled by it).
    """
    require_timeseries(traj)
    ds = traj.timeseries
    walking = traj.outcome is Outcome.WALKING
    if seconds is None:
        period = traj.measures["step_period_s"]
        seconds = PHASE_STEPS * period if period else NO_PERIOD_WINDOW_S
    part = _last(ds, seconds)
    t0, t1 = float(part["time"].values[0]), float(part["time"].values[-1])
    if walking:
        text = f"steady-state phase plane, t = {t0:.2f}..{t1:.2f} s"
    else:
        text = f"phase plane up to {ending(traj)}"
    fig, axes = _new_axes(axes, 2, (9, 4))
    panels = (("theta", r"wheel $\theta_f$", r"$\theta_f$ [rad]", r"$\dot\theta_f$ [rad/s]"),
              ("gamma", r"upper body $\gamma_f$", r"$\gamma_f$ [rad]", r"$\dot\gamma_f$ [rad/s]"))
    for ax, (angle, name, xlabel, ylabel) in zip(axes, panels):
        ax.plot(part[angle].sel(wheel="front"), part["d" + angle].sel(wheel="front"), ".", ms=2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{name}: {text}", fontsize=9)
    return fig or axes[0].figure


def tensions(traj, ax=None, seconds: float = 3.0):
    """Paper Fig. 6(a)/7(a): the four cable tensions over the last ``seconds``, the zero line
    marked; linear cables (the default) can push, shown as negative tension."""
    require_timeseries(traj)
    part = _last(traj.timeseries, seconds)
    fig, ax = _new_axes(ax, 1, (7.5, 3))
    for cable in CABLES:
        ax.plot(part["time"], part["tension"].sel(cable=cable), lw=1, label=CABLE_LABELS[cable])
    if traj.config.spine.cable == "linear":
        zero = "0 N (linear cables: negative = pushing)"
    else:
        zero = "0 N (tension-only cables: slack)"
    ax.axhline(0.0, color="k", lw=0.8, ls="--", label=zero, zorder=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tension [N]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0)
    return fig or ax.figure


def angles(traj, ax=None, seconds: float = 3.0):
    """Paper Fig. 6(b)/7(b): theta_f (left scale) and gamma_f (right scale, its own range) over
    the last ``seconds``."""
    require_timeseries(traj)
    part = _last(traj.timeseries, seconds)
    fig, ax = _new_axes(ax, 1, (7.5, 3))
    ax.plot(part["time"], part["theta"].sel(wheel="front"), lw=1, color="C0",
            label=r"$\theta_f$ (left scale)")
    twin = ax.twinx()
    twin.plot(part["time"], part["gamma"].sel(wheel="front"), lw=1, color="C1",
              label=r"$\gamma_f$ (right scale)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\theta_f$ [rad]", color="C0")
    twin.set_ylabel(r"$\gamma_f$ [rad]", color="C1")
    ax.tick_params(axis="y", colors="C0")
    twin.tick_params(axis="y", colors="C1")
    handles = ax.get_lines()[:1] + twin.get_lines()[:1]
    ax.legend(handles, [h.get_label() for h in handles], loc="upper left",
              bbox_to_anchor=(1.12, 1.0), fontsize=7, borderaxespad=0)
    return fig or ax.figure


def trajectory_figure(traj, path: str | Path | None = None, seconds: float = 3.0):
    """Fig. 5 and Fig. 6 of the paper for one run: phase planes, tensions and angles.

    A run on uneven ground (a terrain profile or the step terrain) gets a third row: the walker
    at its last sample on the ground it walked on, with the hubs' paths over the last ``seconds``
    (:func:`spinewalk.plots.animation.walker_snapshot`). A run on the plain slope is drawn as
    always, without it."""
    from .ground import is_flat

    require_timeseries(traj)
    flat = is_flat(traj)
    if flat:
        fig = plt.figure(figsize=(13, 7), constrained_layout=True)
        grid = fig.add_gridspec(2, 2, width_ratios=[1, 1.6])
    else:
        fig = plt.figure(figsize=(13, 10), constrained_layout=True)
        grid = fig.add_gridspec(3, 2, width_ratios=[1, 1.6], height_ratios=[1, 1, 1.2])
    phase_plane(traj, [fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])])
    tensions(traj, fig.add_subplot(grid[0, 1]), seconds)
    angles(traj, fig.add_subplot(grid[1, 1]), seconds)
    if not flat:
        walker_snapshot(traj, fig.add_subplot(grid[2, :]), seconds)
    s = traj.summary()
    c = traj.config
    speed = "no speed" if s["speed_mps"] is None else f"speed {s['speed_mps']:.4f} m/s"
    gait = s["gait_period"] or "none found"
    fig.suptitle(f"alpha = {c.spine.alpha:g} deg, kappa = {c.spine.kappa:g}, k = {c.spine.k:g} "
                 f"N/m, c = {c.spine.c:g} N s/m: {ending(traj)} ({s['cause']}); {speed}, "
                 f"gait period {gait}", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=130)
        plt.close(fig)
    return fig

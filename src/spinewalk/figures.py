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

from .geometry import CABLES  # noqa: E402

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

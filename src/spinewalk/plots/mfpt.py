"""The figure of a Monte Carlo first-passage-time estimate: how many front steps the failed runs
took, with the MFPT and its interval (docs/model.md, "Stochastic stability")."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def mfpt_figure(result, path: str | Path | None = None, title: str = ""):
    """A histogram of the steps to failure of ``result``'s failed runs (an
    ``analysis.mfpt_stats.MfptResult``), the cap drawn as a line, and the estimate in the title.
    Censored runs (still walking at the cap) are counted in the legend, never drawn as data."""
    hist = result.histogram()
    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    edges, counts = hist["edges"], hist["counts"]
    ax.stairs(counts, edges, fill=True, color="#c0504d", alpha=0.8,
              label=f"{result.estimate.failures} failed runs")
    censored = result.runs - result.estimate.failures
    ax.axvline(result.max_steps, color="0.3", ls="--", lw=1,
               label=f"cap: {censored} runs still walking at {result.max_steps} steps")
    ax.set_xlabel("front steps to failure")
    ax.set_ylabel("runs")
    e = result.estimate
    if e.mfpt_steps is not None:
        lo, hi = e.ci95
        text = f"MFPT = {e.mfpt_steps:.4g} steps (95 %: {lo:.4g} .. {hi:.4g})"
    else:
        text = f"no failure: MFPT > {e.mfpt_lower:.4g} steps (95 %)"
    ax.set_title((title + "\n" if title else "") + text, fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def _values(ds):
    """(value, censored) arrays of a grid MFPT Dataset: the estimate where a run failed, the
    95 % lower bound where none did (censored)."""
    import numpy as np

    mfpt = np.asarray(ds["mfpt_steps"].values, dtype=float)
    lower = np.asarray(ds["mfpt_lower"].values, dtype=float)
    censored = ~np.isfinite(mfpt)
    return np.where(censored, lower, mfpt), censored


def mfpt_curves(curves, axis: str, path: str | Path | None = None, title: str = "",
                xlabel: str | None = None):
    """MFPT (log scale) against one grid axis for several designs: ``curves`` maps a label to a
    1-D Dataset of ``analysis.mfpt.mfpt_grid`` over ``axis``. Each estimate is drawn with its
    95 % interval; where no run failed, only the lower bound is known and is drawn as an open
    upward triangle, never joined to the estimates. With several designs, each is shifted
    sideways by under 2 % of the axis' range so that the intervals do not hide each other."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    n = len(curves)
    for i, (label, ds) in enumerate(curves.items()):
        color = f"C{i}"
        x = np.asarray(ds[axis].values, dtype=float)
        if n > 1 and len(x) > 1:  # each design a little aside, so that the intervals show
            x = x + (i - (n - 1) / 2) * 0.008 * (x.max() - x.min())
        value, censored = _values(ds)
        est = ~censored & (value > 0)
        lo = np.asarray(ds["ci_low"].values, dtype=float)
        hi = np.asarray(ds["ci_high"].values, dtype=float)
        ax.errorbar(x[est], value[est], yerr=[value[est] - lo[est], hi[est] - value[est]],
                    color=color, marker="o", ms=4, capsize=2, lw=1.2, label=label)
        if censored.any():
            ax.plot(x[censored], value[censored], ls="none", marker="^", mfc="none", color=color,
                    ms=7)
    ax.plot([], [], ls="none", marker="^", mfc="none", color="0.3",
            label="no failure: 95 % lower bound")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel or axis)
    ax.set_ylabel("MFPT [front steps]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def mfpt_map(ds, path: str | Path | None = None, title: str = "", xlabel: str | None = None,
             ylabel: str | None = None):
    """The MFPT (log colour) over a 2-D grid (``analysis.mfpt.mfpt_grid``; the first axis on y).
    Cells where no run failed show their lower bound and a '>' mark; cells whose every run
    failed before the first front step are grey."""
    import numpy as np
    from matplotlib.colors import LogNorm

    ydim, xdim = ds["mfpt_steps"].dims
    x = np.asarray(ds[xdim].values, dtype=float)
    y = np.asarray(ds[ydim].values, dtype=float)
    value, censored = _values(ds)
    shown = np.where(value > 0, value, np.nan)
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    finite = shown[np.isfinite(shown)]
    norm = LogNorm(vmin=max(finite.min(), 1.0), vmax=max(finite.max(), 10.0)) if finite.size \
        else None
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.8")
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(shown), shading="nearest", cmap=cmap,
                         norm=norm)
    for j, i in zip(*np.nonzero(censored)):
        ax.text(x[i], y[j], ">", ha="center", va="center", fontsize=7, color="w")
    fig.colorbar(mesh, ax=ax, label="MFPT [front steps]")
    ax.set_xlabel(xlabel or xdim)
    ax.set_ylabel(ylabel or ydim)
    ax.set_title((title + "\n" if title else "")
                 + "'>': no failure (lower bound); grey: fails before the first step",
                 fontsize=9)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig

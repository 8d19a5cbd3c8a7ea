"""The figure of a Monte Carlo first-passage-time estimate: how many front steps the failed runs
took, with the MFPT and its interval (docs/model.md, "Stochastic stability")."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def mfpt_figure(result, path: str | Path | None = None, title: str = ""):
    """A histogram of the steps to failure of ``result``'s failed runs (an
    ``analysis.mfpt.MfptResult``), the cap drawn as a line, and the estimate in the title.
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

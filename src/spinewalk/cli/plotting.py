"""The ``--plot`` options of ``spinewalk simulate`` and ``spinewalk sweep``: checked before any
work is done (a figure that cannot be drawn is an error at once, not after the computing), drawn
after it. Matplotlib is imported only when a figure is asked for.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer

from ..model.params import ParameterError, make_config

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")

SweepPlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="when finished, write the map of the sweep (walking speed, and every "
                   "point's outcome and cause) to PNG, PDF or SVG; needs exactly 2 axes with "
                   "more than one value")]


def check_figure_path(plot: Path) -> None:
    if plot.suffix.lower() not in FIGURE_SUFFIXES:
        raise ParameterError(f"--plot must end in .png, .pdf or .svg, got '{plot.name}'")


def check_run_plot(plot: Path | None, params: Mapping[str, Any]) -> None:
    """``simulate --plot``: the run must keep a time series (output_rate > 0) to be drawn."""
    if plot is None:
        return
    check_figure_path(plot)
    if make_config(**params).run.output_rate <= 0:
        raise ParameterError("--plot draws the run's time series, and output_rate = 0 keeps "
                             "none: leave output_rate at its default or set it > 0")


def check_sweep_plot(plot: Path | None, axes: Mapping[str, Sequence]) -> None:
    """``sweep --plot``: a figure path, and exactly two axes with more than one value."""
    if plot is None:
        return
    check_figure_path(plot)
    from ..plots.study import map_axes

    map_axes({name: len(values) for name, values in axes.items()})


def write_sweep_plot(ds, plot: Path | None) -> None:
    """Draw the map of a finished sweep (see :func:`spinewalk.plots.study.sweep_map`)."""
    if plot is None:
        return
    from ..plots.study import sweep_map

    sweep_map(ds, plot)

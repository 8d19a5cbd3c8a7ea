"""Gait on demand: the current design's limit cycle (Newton shooting,
:func:`spinewalk.analysis.cycles.limit_cycle`), its Floquet multipliers on the unit circle and
one period of it in the phase plane of each wheel."""

from __future__ import annotations

from html import escape

import numpy as np
from bokeh.models import ColumnDataSource
from bokeh.plotting import figure

from ..model.geometry import WHEELS
from ..summary import format_value
from .walker import _WHEEL_COLORS


class GaitView:
    """The multipliers in the complex plane with the unit circle, and the cycle's phase planes."""

    def __init__(self) -> None:
        self.mu = ColumnDataSource({"re": [], "im": [], "modulus": [], "neutral": [],
                                    "color": []}, name="sw-multipliers")
        self.orbit = ColumnDataSource({f"{c}_{w}": [] for c in ("theta", "dtheta") for w in WHEELS})
        f = figure(title="Floquet multipliers (grey: structurally neutral)", width=330, height=330,
                   match_aspect=True, x_range=(-1.3, 1.3), y_range=(-1.3, 1.3),
                   x_axis_label="Re", y_axis_label="Im", tools="hover,pan,wheel_zoom,reset",
                   tooltips=[("mu", "@re{0.0000} + @im{0.0000}i"), ("|mu|", "@modulus{0.0000}")])
        t = np.linspace(0, 2 * np.pi, 200)
        f.line(np.cos(t), np.sin(t), color="#888888", line_dash="dashed")
        f.scatter("re", "im", source=self.mu, size=9, color="color")
        self.circle = f
        p = figure(title="one period of the cycle: phase planes", width=380, height=330,
                   x_axis_label="theta [rad]", y_axis_label="dtheta [rad/s]")
        for w in WHEELS:
            p.line(f"theta_{w}", f"dtheta_{w}", source=self.orbit, color=_WHEEL_COLORS[w],
                   legend_label=w, line_width=1.5)
        p.legend.location = "top_left"
        self.phase = p

    def show(self, cycle, one) -> str:
        """Draw ``cycle`` (a LimitCycle) and ``one`` (its one-period Trajectory); returns the
        HTML table of its numbers."""
        mu = np.asarray(cycle.multipliers)
        neutral = np.asarray(cycle.neutral, dtype=bool)
        self.mu.data = {"re": mu.real, "im": mu.imag, "modulus": np.abs(mu),
                        "neutral": neutral.astype(int),
                        "color": ["#999999" if n else "#d62728" for n in neutral]}
        ts = one.timeseries
        self.orbit.data = {f"{c}_{w}": ts[c].values[:, j] for c in ("theta", "dtheta")
                           for j, w in enumerate(WHEELS)}
        rows = [("period [front steps]", cycle.period),
                ("stable", "yes" if cycle.stable else "no"),
                ("spectral radius", cycle.spectral_radius),
                ("step period [s]", cycle.step_period_s),
                ("speed [m/s]", cycle.speed_mps),
                ("Newton residual", cycle.newton_residuals[-1] if cycle.newton_residuals else None),
                ("time [s]", cycle.elapsed_s)]
        mus = ", ".join(f"{m.real:.4g}{m.imag:+.4g}i" for m in mu)
        body = "".join(f"<tr><td>{escape(k)}</td><td class='sw-gait' data-key='{escape(k)}'>"
                       f"{escape(format_value(v) if not isinstance(v, str) else v)}</td></tr>"
                       for k, v in rows)
        return (f"<table style='font-size:12px'>{body}<tr><td>multipliers</td><td>"
                f"{escape(mus)}</td></tr></table>")

    def clear(self) -> None:
        self.mu.data = {k: [] for k in self.mu.data}
        self.orbit.data = {k: [] for k in self.orbit.data}

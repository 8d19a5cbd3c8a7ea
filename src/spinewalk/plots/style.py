"""What every figure shares: axis labels with units, the outcome colours, the category palette,
how a run ended (for titles) and the check that a run kept a time series to draw.

Labels come from the parameters' own descriptions (the unit in brackets, docs/model.md's names),
so a swept parameter is labelled with its unit whatever it is.
"""

from __future__ import annotations

import re

from matplotlib.colors import hsv_to_rgb, to_rgb

from ..model.params import FIELDS, SECTIONS, ParameterError

# Paper symbols of the parameters most often on an axis (the rest keep their docs/model.md name).
SYMBOLS = {"alpha": r"$\alpha$", "kappa": r"$\kappa = d/L$", "phi": r"$\phi$", "m_l": r"$m_l$",
           "I_l": r"$I_l$", "l_c": r"$l_c$", "mass_ratio": r"$m / m_l$", "ratio": r"$m / m_l$",
           "speed_mps": "walking speed", "step_period_s": "step period", "t_end_s": "end time",
           "step_length_m": "step length", "gait_period": "gait period"}
DIMENSIONLESS = {"kappa", "mass_ratio", "ratio", "N", "rtol", "max_period"}
_UNIT = re.compile(r"\[([^\]]+)\]")

WALKING_COLOR = "#2ca02c"
PENDING_COLOR = "#ffffff"
# Distinct hues for the failure categories (no green: green is walking; no white: pending).
QUALITATIVE = ("#d62728", "#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
               "#bcbd22", "#7f7f7f", "#000080", "#ffd700", "#800000", "#00ced1", "#ff1493",
               "#556b2f", "#d2b48c")
# One colour per outcome where a figure shows outcomes without causes (basins).
OUTCOME_COLORS = {"walking": WALKING_COLOR, "fell": "#d62728", "collapsed": "#ff7f0e",
                  "stalled": "#1f77b4", "lifted_off": "#9467bd", "diverged": "#7f7f7f",
                  "invalid": "#bcbd22", "error": "#17becf", "pending": PENDING_COLOR}


def unit_of(name: str) -> str | None:
    """The unit of a parameter from its description ("-" when dimensionless), or None."""
    if name in DIMENSIONLESS:
        return "-"
    if name not in FIELDS:
        return None
    found = _UNIT.search(SECTIONS[FIELDS[name]].model_fields[name].description or "")
    return found.group(1) if found else None


def param_label(name: str, units: str | None = None) -> str:
    """An axis label for a parameter or a variable: its symbol and its unit in brackets."""
    unit = units or unit_of(name)
    symbol = SYMBOLS.get(name, name)
    return f"{symbol} [{unit}]" if unit else symbol


def category_colors(names: list[str]) -> list[tuple[float, float, float]]:
    """A distinct colour per category: walking green, pending white, the rest qualitative hues
    in order (evenly spaced hues beyond the palette's length)."""
    colors, k = [], 0
    n_other = sum(n not in ("walking", "pending") for n in names)
    for name in names:
        if name == "walking":
            colors.append(to_rgb(WALKING_COLOR))
        elif name == "pending":
            colors.append(to_rgb(PENDING_COLOR))
        else:
            if n_other <= len(QUALITATIVE):
                colors.append(to_rgb(QUALITATIVE[k]))
            else:
                colors.append(tuple(hsv_to_rgb((k / n_other, 0.85, 0.85 - 0.3 * (k % 2)))))
            k += 1
    return colors


def contrast(color) -> str:
    """Black or white, whichever stands out against ``color`` (for outlines and halos)."""
    r, g, b = to_rgb(color)
    return "k" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "w"


ENDINGS = {"fell": "the fall", "collapsed": "collapse", "stalled": "the stall",
           "lifted_off": "lift-off", "diverged": "divergence"}


def require_timeseries(traj) -> None:
    """ParameterError unless the run kept a time series to draw."""
    if traj.timeseries.sizes.get("time", 0) == 0:
        raise ParameterError("this run has no time series to plot (output_rate = 0 keeps events "
                             "only): simulate with output_rate > 0, e.g. --set output_rate=200")


def ending(traj) -> str:
    """'walking at t = 40 s' or 'collapse at t = 3.21 s': how and when the run ended."""
    outcome = str(traj.outcome)
    if outcome == "walking":
        return f"walking at t = {traj.t_final:.3g} s"
    return f"{ENDINGS.get(outcome, outcome)} at t = {traj.t_final:.3g} s"

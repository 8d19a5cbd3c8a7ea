"""The summary of a run: one table of its fields, for ``Trajectory.summary()``, stores, CLI tables
and docs.

Each field has its name (the key of ``Trajectory.summary()``), the dtype it is stored with (a
numpy dtype string: ``outcome`` and ``cause`` are stored as integer codes, ``Outcome.code`` and
the ``Cause`` value), the fill a store writes where the summary has None, its units and a
description. ``Trajectory.summary()`` is checked against this table: a key that is not here, or
one that is missing, is an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class SummaryField:
    """One field of a run's summary."""

    name: str
    dtype: str  # numpy dtype of the stored value
    fill: Any  # stored where the summary has None (or for a run not done)
    units: str  # "" for codes and texts, "1" for ratios
    description: str
    json: type  # type of the value in summary(): str, float or int
    nullable: bool = False  # None where undefined (e.g. the speed of a run that fell)
    stored: bool = True  # a sweep store holds it (False: the run's summary only)


_NONE_INT = "; -1 where undefined"
SUMMARY_FIELDS: tuple[SummaryField, ...] = (
    SummaryField("outcome", "i1", -1, "", "how the run ended: spinewalk.Outcome (its text in the "
                 "summary, Outcome.code stored; -1 pending)", str),
    SummaryField("cause", "i1", -1, "", "why the run ended: spinewalk.Cause (its message in the "
                 "summary, its value stored)", str),
    SummaryField("t_end_s", "f8", math.nan, "s", "time at which the run ended", float),
    SummaryField("speed_mps", "f8", math.nan, "m/s", "walking speed over the last 10 front steps",
                 float, True),
    SummaryField("step_period_s", "f8", math.nan, "s", "front wheel's step period", float, True),
    SummaryField("step_period_rear_s", "f8", math.nan, "s", "rear wheel's step period", float,
                 True),
    SummaryField("step_length_m", "f8", math.nan, "m", "front foot's advance per step", float,
                 True),
    SummaryField("phase_lag", "f8", math.nan, "1", "rear impact after front impact, in step "
                 "periods", float, True),
    SummaryField("gait_period", "i2", 0, "steps", "period of the gait in front steps; 0 stored "
                 "for none (not walking, or no period up to max_period: multi-period)", int, True),
    SummaryField("distance_m", "f8", math.nan, "m", "distance the hubs' midpoint went from the "
                 "start to the end of the run, along the mean slope", float),
    SummaryField("n_steps_front", "i4", -1, "steps", "forward steps of the front wheel"
                 + _NONE_INT, int),
    SummaryField("n_steps_rear", "i4", -1, "steps", "forward steps of the rear wheel" + _NONE_INT,
                 int),
    SummaryField("energy_residual_rel", "f8", math.nan, "1", "(E(t)-E(0)+losses-W_net)/E(0): "
                 "integrator check", float),
    SummaryField("min_normal_force_N", "f8", math.nan, "N", "smallest stance normal force seen",
                 float),
    SummaryField("lift_off_time_s", "f8", math.nan, "s", "first negative normal force (None / "
                 "NaN: none)", float, True),
    SummaryField("impact_loss_J", "f8", math.nan, "J", "energy lost in impacts", float),
    SummaryField("damping_loss_J", "f8", math.nan, "J", "energy dissipated in the cables", float),
    SummaryField("actuator_work_J", "f8", math.nan, "J", "positive work of the actuators (cables, "
                 "hinges) over the run, sum_j of the integral of max(P_j, 0) (0: passive)", float),
    SummaryField("actuator_net_work_J", "f8", math.nan, "J", "net work of the actuators (cables, hinges) "
                 "over the run, sum_j of the integral of P_j", float),
    SummaryField("cot", "f8", math.nan, "1", "mechanical cost of transport W+ / (M g Dx) over "
                 "the last 10 front steps (0: passive)", float, True),
    SummaryField("specific_resistance", "f8", math.nan, "1", "(W_gravity + W+) / (M g Dx) over "
                 "the last 10 front steps (sin(phi) for a passive periodic gait)", float, True),
    SummaryField("extra_tension_max_N", "f8", math.nan, "N", "largest tension of an extra "
                 "cable over the touchdowns and samples of the run (None: no extra cables; "
                 "not kept in sweep stores)", float, True, stored=False),
)
SUMMARY_NAMES: tuple[str, ...] = tuple(f.name for f in SUMMARY_FIELDS)
_BY_NAME = {f.name: f for f in SUMMARY_FIELDS}


class SummaryError(ValueError):
    """A summary that does not follow SUMMARY_FIELDS (a bug in whatever built it)."""


def field(name: str) -> SummaryField:
    """The field called ``name``; KeyError naming the known ones otherwise."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"no summary field '{name}' (known: {', '.join(SUMMARY_NAMES)})") from None


def check_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """``summary`` itself, in SUMMARY_FIELDS order, once its keys and value types are checked."""
    unknown = [k for k in summary if k not in _BY_NAME]
    missing = [k for k in SUMMARY_NAMES if k not in summary]
    if unknown or missing:
        raise SummaryError(f"summary keys do not match spinewalk.summary.SUMMARY_FIELDS: unknown "
                           f"{unknown}, missing {missing}")
    for f in SUMMARY_FIELDS:
        value = summary[f.name]
        if value is None:
            if not f.nullable:
                raise SummaryError(f"summary field '{f.name}' is None but always defined")
        elif not isinstance(value, f.json) or (f.json is int and isinstance(value, bool)):
            raise SummaryError(f"summary field '{f.name}' = {value!r} is not a {f.json.__name__}")
    return {name: summary[name] for name in SUMMARY_NAMES}


def format_value(value: Any) -> str:
    """A summary value as ``spinewalk simulate`` prints it (and the explorer shows it): floats to
    6 significant digits (3 after the point in exponent form below 1e-3), None as "none"."""
    if isinstance(value, float):
        return f"{value:.6g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3e}"
    return "none" if value is None else str(value)


def label(f: SummaryField) -> str:
    """``name [units]`` for table headers (no brackets for codes, texts and ratios)."""
    return f.name if f.units in ("", "1") else f"{f.name} [{f.units}]"


def markdown_table() -> str:
    """The fields as a markdown table (name, units, stored as, description), for docs."""
    rows = ["| field | units | stored as | description |", "| --- | --- | --- | --- |"]
    for f in SUMMARY_FIELDS:
        units = f.units or "-"
        rows.append(f"| `{f.name}` | {units} | {f.dtype} | {f.description} |")
    return "\n".join(rows) + "\n"

"""Sweep grids: axes from the command line (``alpha=90:175:5``) or a TOML file, checked into a
:class:`Sweep` (the axes and every other parameter) before any work starts."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..model.params import (
    FIELDS,
    SECTIONS,
    Config,
    ParameterError,
    check_exponent,
    flatten_params,
    make_config,
    parse_value,
    read_toml,
)

MAX_POINTS = 10**9  # a grid this big is a typo, not a study

_FRACTION = re.compile(r"^[+-]?\d+/\d+$")
def _number(text: str, where: str) -> Fraction:
    """An exact number from '5', '0.1', '1e-3' or '1/15' (exact so that ranges count right)."""
    text = text.strip()
    check_exponent(text, where)
    try:
        value = Fraction(text)
    except (ValueError, ZeroDivisionError):
        raise ParameterError(f"{where}: '{text}' is not a number (a decimal or a fraction "
                             f"like 1/15)") from None
    return value


def _range(start: Fraction, stop: Fraction, step: Fraction, where: str) -> list:
    """start, start+step, ... up to and including stop (exact arithmetic, then floats)."""
    if step == 0:
        raise ParameterError(f"{where}: the step must not be 0")
    if (stop - start) * step < 0:
        raise ParameterError(f"{where}: a step of {step} never goes from {start} to {stop}")
    n = math.floor((stop - start) / step) + 1
    if n > MAX_POINTS:
        raise ParameterError(f"{where}: {n} values is too many")
    values = [start + i * step for i in range(n)]
    if all(v.denominator == 1 for v in (start, step)):
        return [int(v) for v in values]
    return [_float(v, where) for v in values]


def _float(value: Fraction, where: str) -> float:
    try:
        return float(value)
    except OverflowError:
        raise ParameterError(f"{where}: a value is out of range (beyond a float's "
                             f"1.8e308)") from None


def _list_item(text: str, where: str) -> Any:
    text = text.strip()
    if not text:
        raise ParameterError(f"{where}: empty value in the list")
    if _FRACTION.match(text):
        return _float(_number(text, where), where)
    return parse_value(text)


def parse_values(name: str, spec: str) -> list:
    """The values of one axis from ``start:stop:step`` (stop included) or ``v1,v2,...``.

    Numbers may be fractions (``kappa=1/15:14/15:1/15``); a single value is a one-point axis.
    """
    where = f"grid '{name}={spec}'"
    spec = spec.strip()
    if not spec:
        raise ParameterError(f"{where}: no values (expected start:stop:step or v1,v2,...)")
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ParameterError(f"{where}: a range is start:stop:step (stop included), "
                                 f"e.g. alpha=90:175:5")
        start, stop, step = (_number(p, where) for p in parts)
        return _range(start, stop, step, where)
    return [_list_item(item, where) for item in spec.split(",")]


def parse_grid_spec(text: str) -> tuple[str, list]:
    """``NAME=SPEC`` from the command line (``--grid alpha=90:175:5``, ``--grid k=200,500``)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f"malformed --grid '{text}': expected NAME=start:stop:step or "
                             f"NAME=v1,v2,..., e.g. --grid alpha=90:175:5")
    check_name(name)
    return name, parse_values(name, spec)


def check_name(name: str) -> None:
    """A swept name must be a parameter (docs/model.md names)."""
    if name not in FIELDS:
        raise ParameterError(f"unknown parameter '{name}' in the grid (known: "
                             f"{', '.join(FIELDS)})")


def _toml_axis(name: str, value: Any, where: str) -> list:
    """An axis from a TOML value: a list, a spec string, or a table {start, stop, step}."""
    if isinstance(value, str):
        return parse_values(name, value)
    if isinstance(value, list):
        return list(value)
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"values"} and isinstance(value["values"], list):
            return list(value["values"])
        if keys == {"start", "stop", "step"}:
            nums = [value[k] for k in ("start", "stop", "step")]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in nums):
                raise ParameterError(f"{where}: start, stop and step must be numbers")
            return _range(*(Fraction(v) if isinstance(v, int) else Fraction(repr(v))
                            for v in nums), where)
    raise ParameterError(f"{where}: an axis is a list, a string 'start:stop:step' or a table "
                         f"{{start = .., stop = .., step = ..}}")


def load_sweep_toml(path: str | Path) -> tuple[dict[str, list], dict[str, Any]]:
    """(grid, base) from a TOML file: a ``[grid]`` table of axes, and any parameters beside it
    (flat, or in [walker]/[spine]/[run] tables, as in a ``--config`` file)::

        [grid]
        alpha = "90:175:5"
        kappa = {start = 0.1, stop = 0.9, step = 0.1}
        k = [200, 500]
        [run]
        t_end = 40
    """
    path = Path(path)
    data = read_toml(path, "grid file")
    table = data.pop("grid", None)
    if not isinstance(table, dict) or not table:
        raise ParameterError(f"{path}: no [grid] table (e.g. [grid] alpha = \"90:175:5\")")
    grid = {}
    for name, value in table.items():
        check_name(name)
        grid[name] = _toml_axis(name, value, f"{path}: grid '{name}'")
    base = flatten_params(data, path)
    return grid, base


def plain(value: Any) -> Any:
    """A Python scalar (JSON- and pydantic-ready) from a numpy one."""
    return value.item() if isinstance(value, np.generic) else value


@dataclass(frozen=True)
class Sweep:
    """The axes (swept parameter -> its values, in order) and every other parameter."""

    axes: dict[str, list]
    base: dict[str, Any]

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def coords(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(values) for name, values in self.axes.items()}

    def points(self, slices: tuple[slice, ...]) -> list[dict[str, Any]]:
        """The parameter overrides of every point in a block, in C order."""
        ranges = [self.axes[d][s] for d, s in zip(self.dims, slices)]
        mesh = np.stack(np.meshgrid(*[np.arange(len(r)) for r in ranges], indexing="ij"), -1)
        return [{d: ranges[j][i] for j, (d, i) in enumerate(zip(self.dims, idx))}
                for idx in mesh.reshape(-1, len(self.dims))]


def _coerced(config: Config, name: str) -> Any:
    return getattr(getattr(config, FIELDS[name]), name)


def make_sweep(grid: Mapping[str, Any], base: Mapping[str, Any] | None = None) -> Sweep:
    """Check a grid and its fixed parameters, as early and as clearly as possible.

    ``grid``: parameter -> values (a sequence, or a spec string ``"90:175:5"`` / ``"1,2"``).
    ``base``: every other parameter by docs/model.md name; a swept name in it is overridden by the
    grid. Sweeps keep summaries only, so ``output_rate`` defaults to 0 (no time series).
    Each value is checked against ``base``; a point that is invalid only in combination with
    another swept value (``a`` and ``kappa``) is run and recorded with outcome "invalid".
    """
    if not isinstance(grid, Mapping) or not grid:
        raise ParameterError("a sweep needs a grid: at least one parameter with its values, "
                             "e.g. {'alpha': [140, 150]} or --grid alpha=90:175:5")
    base = {"output_rate": 0.0, **dict(base or {})}
    for name in grid:
        base.pop(name, None)
    config = make_config(**base)
    axes: dict[str, list] = {}
    for name, values in grid.items():
        check_name(name)
        if isinstance(values, str):
            values = parse_values(name, values)
        elif isinstance(values, (Mapping, bytes)) or not isinstance(values, (Sequence, np.ndarray,
                                                                              range)):
            raise ParameterError(f"grid '{name}': expected a sequence of values, got "
                                 f"{type(values).__name__}")
        values = [plain(v) for v in np.asarray(values, dtype=object).reshape(-1)]
        if not values:
            raise ParameterError(f"grid '{name}' has no values")
        checked = []
        for v in values:
            if v is None or not isinstance(v, (int, float, str, bool)):
                raise ParameterError(f"grid '{name}': value {v!r} is not a number, a boolean or "
                                     f"a word")
            try:
                checked.append(_coerced(make_config(config, **{name: v}), name))
            except ParameterError as err:
                raise ParameterError(f"grid '{name}': {err}") from None
        if len(set(checked)) != len(checked):
            dup = next(v for v in checked if checked.count(v) > 1)
            raise ParameterError(f"grid '{name}' repeats the value {dup!r}")
        if len({type(v) for v in checked}) > 1:
            raise ParameterError(f"grid '{name}' mixes types: {checked!r}")
        axes[name] = checked
    size = math.prod(len(v) for v in axes.values())
    if size > MAX_POINTS:
        raise ParameterError(f"the grid has {size} points; more than {MAX_POINTS} is a mistake")
    fixed = {}
    for section in SECTIONS:
        for name, value in getattr(config, section).model_dump().items():
            if name not in axes:
                fixed[name] = value
    return Sweep(axes, fixed)



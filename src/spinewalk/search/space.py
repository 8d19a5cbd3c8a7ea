"""The search space of a study: one :class:`Dimension` per searched parameter, parsed from the
command line (``--param alpha=90:175``) or a TOML ``[param]`` table, and checked before any study
is opened.

Specs (``NAME`` is any parameter of docs/model.md, i.e. any field of the model's ``Config``):

- ``NAME=LO:HI``: a float in [LO, HI] (uniform);
- ``NAME=LO:HI:log``: a float in [LO, HI], log-uniform (LO > 0);
- ``NAME=LO:HI:int``: an integer in [LO, HI] (integer parameters such as ``N`` are always this);
- ``NAME=v1,v2,...``: one of the listed values (a categorical choice).

Numbers may be fractions (``kappa=1/15:14/15``). Every bound and every choice is checked against
the model with the other parameters (a ParameterError naming the problem), so a study never
starts on a space whose corners cannot run.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..model.params import (
    FIELDS,
    SECTIONS,
    ParameterError,
    check_exponent,
    make_config,
    parse_value,
    unknown_name,
)

KINDS = ("float", "log", "int", "choice")
GRID_POINTS = 10  # values per float dimension of the grid sampler (choices and ints: all)
MAX_GRID_INT = 1000  # an integer range this wide is not a grid


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: ``kind`` is "float", "log", "int" or "choice"."""

    name: str
    kind: str
    low: float | int | None = None
    high: float | int | None = None
    choices: tuple = ()

    def spec(self) -> str:
        """The command-line spec this dimension is parsed from (``alpha=90:175``)."""
        if self.kind == "choice":
            return f"{self.name}=" + ",".join(str(c) for c in self.choices)
        tail = "" if self.kind == "float" else f":{self.kind}"
        return f"{self.name}={self.low:g}:{self.high:g}{tail}"

    def record(self) -> dict[str, Any]:
        """JSON-ready, for the study's fingerprint."""
        if self.kind == "choice":
            return {"name": self.name, "kind": self.kind, "choices": list(self.choices)}
        return {"name": self.name, "kind": self.kind, "low": self.low, "high": self.high}

    def distribution(self):
        """The Optuna distribution of this dimension."""
        import optuna.distributions as d

        if self.kind == "choice":
            return d.CategoricalDistribution(self.choices)
        if self.kind == "int":
            return d.IntDistribution(int(self.low), int(self.high))
        return d.FloatDistribution(float(self.low), float(self.high), log=self.kind == "log")

    def suggest(self, trial) -> Any:
        """This dimension's value for an Optuna trial (its sampler chooses)."""
        if self.kind == "choice":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.low), int(self.high))
        return trial.suggest_float(self.name, float(self.low), float(self.high),
                                   log=self.kind == "log")

    def grid(self) -> list:
        """The values the grid sampler tries (GRID_POINTS per float range)."""
        if self.kind == "choice":
            return list(self.choices)
        if self.kind == "int":
            if self.high - self.low + 1 > MAX_GRID_INT:
                raise ParameterError(f"--sampler grid: '{self.spec()}' has more than "
                                     f"{MAX_GRID_INT} values; give a list NAME=v1,v2,...")
            return list(range(int(self.low), int(self.high) + 1))
        lo, hi = float(self.low), float(self.high)
        if self.kind == "log":
            r = math.log(hi / lo)
            return [lo * math.exp(r * i / (GRID_POINTS - 1)) for i in range(GRID_POINTS)]
        return [lo + (hi - lo) * i / (GRID_POINTS - 1) for i in range(GRID_POINTS)]


def _is_int_field(name: str) -> bool:
    return SECTIONS[FIELDS[name]].model_fields[name].annotation is int


def _number(text: str, where: str) -> float:
    check_exponent(text, where)  # (1e999999999 exactly would take hours)
    try:
        return float(Fraction(text.strip()))
    except (ValueError, ZeroDivisionError):
        raise ParameterError(f"{where}: '{text.strip()}' is not a number (a decimal or a "
                             f"fraction like 1/15)") from None
    except OverflowError:
        raise ParameterError(f"{where}: '{text.strip()}' is out of range (beyond a float's "
                             f"1.8e308)") from None


def parse_param(text: str) -> Dimension:
    """A :class:`Dimension` from ``NAME=LO:HI[:log|:int]`` or ``NAME=v1,v2,...``."""
    name, sep, spec = text.partition("=")
    name, spec = name.strip(), spec.strip()
    if not sep or not name or not spec:
        raise ParameterError(f"malformed --param '{text}': expected NAME=LO:HI, NAME=LO:HI:log, "
                             f"NAME=LO:HI:int or NAME=v1,v2,...")
    return make_dimension(name, spec)


def make_dimension(name: str, spec: str | Sequence) -> Dimension:
    """A :class:`Dimension` of parameter ``name`` from a spec string or a list of choices."""
    if name not in FIELDS:
        raise ParameterError(unknown_name(name, list(FIELDS)) + " (in --param)")
    where = f"--param '{name}={spec}'" if isinstance(spec, str) else f"--param '{name}'"
    if not isinstance(spec, str):
        values = list(spec)
        if not values:
            raise ParameterError(f"{where}: an empty list of choices")
        return _choices(name, values, where)
    if ":" in spec:
        parts = [p.strip() for p in spec.split(":")]
        kind = "float"
        if len(parts) == 3:
            kind = parts[2].lower()
            if kind not in ("log", "int"):
                raise ParameterError(f"{where}: the third part must be 'log' or 'int', got "
                                     f"'{parts[2]}'")
        elif len(parts) != 2:
            raise ParameterError(f"{where}: a range is LO:HI, LO:HI:log or LO:HI:int")
        low, high = (_number(p, where) for p in parts[:2])
        if _is_int_field(name):
            if kind == "log":
                raise ParameterError(f"{where}: '{name}' is an integer; give LO:HI:int")
            kind = "int"
        if kind == "int":
            if low != int(low) or high != int(high):
                raise ParameterError(f"{where}: an integer range needs integer bounds")
            low, high = int(low), int(high)
            if low > high:
                raise ParameterError(f"{where}: an inverted range (LO = {low} > HI = {high})")
            if low == high:
                raise ParameterError(f"{where}: an empty range (LO = HI = {low}); give a fixed "
                                     f"value with --set {name}={low}")
        else:
            if low > high:
                raise ParameterError(f"{where}: an inverted range (LO = {low:g} > HI = {high:g})")
            if low == high:
                raise ParameterError(f"{where}: an empty range (LO = HI = {low:g}); give a fixed "
                                     f"value with --set {name}={low:g}")
            if kind == "log" and low <= 0:
                raise ParameterError(f"{where}: a log range needs LO > 0, got {low:g}")
        return Dimension(name, kind, low, high)
    items = [s.strip() for s in spec.split(",")]
    if any(not s for s in items):
        raise ParameterError(f"{where}: an empty value in the list of choices")
    values = [_number(s, where) if "/" in s else parse_value(s) for s in items]
    if len(values) == 1:
        raise ParameterError(f"{where}: one value is no search; give --set {name}={items[0]}, "
                             f"a range LO:HI or several choices v1,v2,...")
    return _choices(name, values, where)


def _choices(name: str, values: list, where: str) -> Dimension:
    if not all(isinstance(v, (str, int, float, bool)) for v in values):  # before hashing them
        raise ParameterError(f"{where}: choices must be numbers, booleans or words")
    if len(set(values)) != len(values):
        raise ParameterError(f"{where}: a choice is listed twice")
    return Dimension(name, "choice", choices=tuple(values))


def make_space(params: Sequence[str] | Mapping[str, str | Sequence] | Sequence[Dimension],
               base: Mapping[str, Any] | None = None) -> tuple[Dimension, ...]:
    """The checked search space: specs (``["alpha=90:175", ...]``), a mapping ``{name: spec or
    choices}`` or Dimensions. Each bound and choice must make a valid Config with ``base``; a
    parameter searched and also fixed in ``base`` is refused."""
    if isinstance(params, Mapping):
        dims = [make_dimension(str(k), v) for k, v in params.items()]
    else:
        dims = [p if isinstance(p, Dimension) else parse_param(p) for p in params]
    if not dims:
        raise ParameterError("nothing to search: give at least one --param NAME=LO:HI")
    seen: set[str] = set()
    for d in dims:
        if d.name in seen:
            raise ParameterError(f"--param '{d.name}' is given twice")
        seen.add(d.name)
    base = dict(base or {})
    clash = [d.name for d in dims if d.name in base]
    if clash:
        raise ParameterError(f"'{clash[0]}' is both searched (--param) and fixed (--set/--config)"
                             f"; give it once")
    make_config(**base)  # the fixed parameters alone
    for d in dims:
        values = d.choices if d.kind == "choice" else (d.low, d.high)
        for v in values:
            try:
                make_config(**base, **{d.name: v})
            except ParameterError as err:
                raise ParameterError(f"--param '{d.spec()}': {d.name} = {v!r} cannot run: "
                                     f"{err}") from None
    return tuple(dims)


def space_of_record(record: Sequence[Mapping[str, Any]]) -> tuple[Dimension, ...]:
    """The Dimensions of a study's fingerprint (:meth:`Dimension.record`)."""
    return tuple(Dimension(r["name"], r["kind"], r.get("low"), r.get("high"),
                           tuple(r.get("choices", ()))) for r in record)


__all__ = ["GRID_POINTS", "KINDS", "Dimension", "load_search_toml", "make_dimension", "make_space",
           "parse_param",
           "space_of_record"]


def load_search_toml(path) -> tuple[dict[str, Any], list[str], list[str], dict[str, Any]]:
    """(space, objectives, constraints, fixed parameters) of a TOML file::

        [param]                       # the search space: NAME = "LO:HI[:log|:int]" or a list
        alpha = "90:175"
        kappa = "1/15:14/15"
        cable = ["linear", "tension_only"]

        [optimize]
        objective = ["speed_mps:max"]
        constraint = ["walking"]

        k = 500                       # any other parameter, flat or in [walker]/[spine]/[run]
    """
    from ..model.params import flatten_params, read_toml

    data = read_toml(path, "--space file")
    space = data.pop("param", {})
    options = data.pop("optimize", {})
    if not isinstance(space, dict) or not isinstance(options, dict):
        raise ParameterError(f"{path}: [param] and [optimize] must be tables")
    unknown = [k for k in options if k not in ("objective", "constraint")]
    if unknown:
        raise ParameterError(f"{path}: unknown key '{unknown[0]}' in [optimize] (known: "
                             f"objective, constraint)")

    def strings(key: str) -> list[str]:
        value = options.get(key, [])
        value = [value] if isinstance(value, str) else value
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ParameterError(f"{path}: [optimize] {key} must be a string or a list of them")
        return value

    for name, spec in space.items():
        if not isinstance(spec, (str, list)):
            raise ParameterError(f"{path}: [param] {name} must be a string 'LO:HI' or a list "
                                 f"of choices")
    return dict(space), strings("objective"), strings("constraint"), flatten_params(data, path)

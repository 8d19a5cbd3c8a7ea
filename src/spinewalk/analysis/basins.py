"""Basins of attraction: which attractor or outcome each start state reaches.

A basin is a 2-D grid of start states: the paper's start (Eq. 22, the spine in its rest shape)
with two of its quantities (:data:`AXES`) set to each pair of values. Each start is simulated for
``config.run.t_end`` and classified:

- a failure outcome (fell, collapsed, stalled, lifted_off, diverged), by name;
- a walking run whose section states (right after the front touchdowns) repeat with a period
  n <= max_period to within ``tol`` over its last steps: an attractor, told apart from the others
  by its period, its foot gap (a conserved parameter of the cycle, docs/model.md: two starts can reach
  "the same" gait with the feet one step further apart, a different attractor) and its orbit;
- a walking run that has not settled on a cycle ("walking, not periodic": multi-period,
  quasi-periodic, chaotic or still in its transient at t_end).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from ..metrics import gait_period
from ..model.geometry import State, check_start, rest_state
from ..model.outcomes import Outcome
from ..model.params import Config, ParameterError, make_config
from ..simulate import simulate
from ..studies.executors import map_ordered
from .section import SECTION_COORDS

AXES = {
    "dtheta_r": "rear wheel's initial rate [rad/s]",
    "dtheta_f": "front wheel's initial rate [rad/s]",
    "dgamma_r": "rear rod's initial rate [rad/s]",
    "dgamma_f": "front rod's initial rate [rad/s]",
    "gamma_r": "rear rod's initial angle [rad]",
    "gamma_f": "front rod's initial angle [rad]",
    "spread": "the X opened from its rest shape, gamma_r += s/2, gamma_f -= s/2 [deg]",
    "theta_r": "rear leg's initial angle [rad] (within phi +- pi/N)",
    "theta_f": "front leg's initial angle [rad] (within phi +- pi/N)",
}
_INDEX = {"theta_r": (0, 2), "gamma_r": (0, 3), "theta_f": (0, 6), "gamma_f": (0, 7),
          "dtheta_r": (1, 2), "dgamma_r": (1, 3), "dtheta_f": (1, 6), "dgamma_f": (1, 7)}
# Section states repeating within this [rad, rad/s] over the last steps count as a cycle; looser
# than Run.gait_tol (1e-6), since a start far away may still be settling at t_end.
PERIOD_TOL = 1e-5
# Two cycles closer than this [rad, rad/s] (and with equal period and gap) are one attractor.
ATTRACTOR_TOL = 1e-3
GAP_TOL = 1e-6  # m
APERIODIC = "walking, not periodic"
INVALID = "invalid start"


def start_state(config: Config, values: Mapping[str, float]) -> State:
    """The paper's start (Eq. 22) with some quantities of :data:`AXES` set."""
    s = rest_state(config)
    q, qd = s.q.copy(), s.qdot.copy()
    for name, v in values.items():
        if name == "spread":
            q[3] += math.radians(v) / 2
            q[7] -= math.radians(v) / 2
        elif name in _INDEX:
            which, i = _INDEX[name]
            (q if which == 0 else qd)[i] = v
        else:
            raise ParameterError(f"unknown basin axis '{name}' (known: {', '.join(AXES)})")
    state = State(q, qd)
    check_start(state, config)
    return state


@dataclass
class Attractor:
    """One class of the basin picture: an attractor, a failure outcome, or aperiodic walking."""

    name: str
    kind: str  # "cycle", a failure outcome, APERIODIC or INVALID
    period: int | None = None
    gap_m: float | None = None
    speed_mps: float | None = None
    orbit: np.ndarray | None = None  # (period, 7) section coordinates
    count: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "period": self.period,
                "gap_m": self.gap_m, "speed_mps": self.speed_mps, "count": self.count,
                "orbit": None if self.orbit is None else
                [dict(zip(SECTION_COORDS, map(float, row))) for row in self.orbit]}


@dataclass
class Basin:
    """The basin picture: ``labels[iy, ix]`` indexes :attr:`classes`."""

    config: Config
    x_name: str
    x_values: np.ndarray
    y_name: str
    y_values: np.ndarray
    labels: np.ndarray
    classes: list[Attractor] = field(default_factory=list)
    elapsed_s: float = 0.0

    @property
    def x_label(self) -> str:
        """The x axis's quantity in words, with its unit (:data:`AXES`)."""
        return AXES.get(self.x_name, self.x_name)

    @property
    def y_label(self) -> str:
        """The y axis's quantity in words, with its unit (:data:`AXES`)."""
        return AXES.get(self.y_name, self.y_name)

    def fractions(self) -> dict[str, float]:
        """Share of the starts that reach each class."""
        n = self.labels.size
        return {c.name: c.count / n for c in self.classes}

    def to_dict(self) -> dict[str, Any]:
        return {"x": {"name": self.x_name, "values": list(map(float, self.x_values))},
                "y": {"name": self.y_name, "values": list(map(float, self.y_values))},
                "labels": self.labels.tolist(),
                "classes": [c.to_dict() for c in self.classes],
                "fractions": self.fractions(), "elapsed_s": self.elapsed_s}

    def to_dataset(self) -> xr.Dataset:
        return xr.Dataset(
            {"label": ((self.y_name, self.x_name), self.labels,
                       {"flag_values": list(range(len(self.classes))),
                        "flag_meanings": " ".join(c.name.replace(" ", "_")
                                                  for c in self.classes)})},
            coords={self.x_name: self.x_values, self.y_name: self.y_values})


def _run_start(config: Config, values: dict[str, float], tol: float) -> dict[str, Any]:
    """Simulate one start and describe where it went (picklable, for worker processes)."""
    try:
        state = start_state(config, values)
    except ParameterError as err:
        return {"kind": INVALID, "why": str(err)}
    traj = simulate(config, state=state)
    if traj.outcome is not Outcome.WALKING:
        return {"kind": traj.outcome.value}
    sec = traj.poincare()
    n = gait_period(sec, config.run.max_period, tol)
    if n is None:
        return {"kind": APERIODIC}
    return {"kind": "cycle", "period": n, "gap": float(sec[-1, 7]),
            "orbit": sec[-n:, :7].copy(), "speed": traj.measures["speed_mps"]}


def _run_row(args) -> list[dict[str, Any]]:
    config, x_name, xs, y_name, y, tol = args
    return [_run_start(config, {x_name: float(x), y_name: float(y)}, tol) for x in xs]


def _same_orbit(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    if a.shape != b.shape:
        return False
    return any(np.max(np.abs(np.roll(a, s, axis=0) - b)) < tol for s in range(len(a)))


def basin(config: Config | Mapping[str, Any] | None = None,
          x: tuple[str, Sequence[float]] = ("dtheta_r", np.linspace(0.5, 4.0, 15)),
          y: tuple[str, Sequence[float]] = ("dtheta_f", np.linspace(0.5, 4.0, 15)), *,
          tol: float = PERIOD_TOL, attractor_tol: float = ATTRACTOR_TOL,
          workers: int | None = 1, **params: Any) -> Basin:
    """Classify a grid of start states (two of :data:`AXES` varied about Eq. 22).

    ``config``: a Config, a dict of docs/model.md parameters or None, ``params`` overriding by
    name (``t_end`` sets how long each start runs). ``workers`` > 1 runs rows in that many
    processes (the studies' executor layer: a dead worker costs only its row). Ctrl-C stops the
    workers and raises KeyboardInterrupt.
    """
    t0 = time.perf_counter()
    if isinstance(config, Config):
        config = make_config(config, **params)
    else:
        config = make_config(**{**(config or {}), **params})
    config = config.replace(output_rate=0.0)
    (x_name, xs), (y_name, ys) = x, y
    for name in (x_name, y_name):
        if name not in AXES:
            raise ParameterError(f"unknown basin axis '{name}' (known: {', '.join(AXES)})")
    if x_name == y_name:
        raise ParameterError("the two basin axes must differ")
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    if xs.size == 0 or ys.size == 0:
        raise ParameterError("each basin axis needs at least one value")
    jobs = [((config, x_name, xs, y_name, float(yv), tol),) for yv in ys]
    rows = map_ordered(_run_row, jobs, workers=1 if workers is None else workers)
    classes: list[Attractor] = []
    by_name: dict[str, int] = {}
    labels = np.zeros((len(ys), len(xs)), dtype=int)
    cycles = 0
    for iy, row in enumerate(rows):
        for ix, r in enumerate(row):
            if r["kind"] != "cycle":
                if r["kind"] not in by_name:
                    by_name[r["kind"]] = len(classes)
                    classes.append(Attractor(r["kind"], r["kind"]))
                k = by_name[r["kind"]]
            else:
                k = next((i for i, c in enumerate(classes) if c.kind == "cycle"
                          and c.period == r["period"] and abs(c.gap_m - r["gap"]) < GAP_TOL
                          and _same_orbit(c.orbit, r["orbit"], attractor_tol)), None)
                if k is None:
                    cycles += 1
                    speed = r["speed"]
                    name = (f"cycle {cycles}: period-{r['period']}, gap {r['gap']:.3f} m"
                            + (f", {speed:.3f} m/s" if speed is not None else ""))
                    k = len(classes)
                    classes.append(Attractor(name, "cycle", r["period"], r["gap"], speed,
                                             r["orbit"]))
            classes[k].count += 1
            labels[iy, ix] = k
    return Basin(config, x_name, xs, y_name, ys, labels, classes, time.perf_counter() - t0)

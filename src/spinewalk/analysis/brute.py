"""Brute-force bifurcation diagrams: section states of the last steps of plain runs (paper
Fig. 8, docs/gait.md)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.geometry import rest_state
from ..model.outcomes import Outcome
from ..model.params import Config, ParameterError, as_config
from ..simulate import simulate
from .branch import with_param
from .cycles import LimitCycle
from .section import N_SECTION, SECTION_COORDS, section_state

# ---- brute-force bifurcation diagram -----------------------------------------------------------


@dataclass
class BruteForce:
    """Plain runs from the rest shape at each parameter value (paper Fig. 8): the section states
    of the last ``n_last`` front steps, with outcome, gait period and speed."""

    param: str
    values: np.ndarray
    sections: list[np.ndarray]  # per value: (n_last, 8) section states (with the gap), or empty
    outcomes: list[str]
    gait_periods: list[int | None]
    speeds: list[float | None]

    def coordinate(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(parameter values, section values) flattened for a scatter plot."""
        j = SECTION_COORDS.index(name) if name in SECTION_COORDS else 7
        xs, ys = [], []
        for v, sec in zip(self.values, self.sections):
            if len(sec):
                xs.append(np.full(len(sec), v))
                ys.append(sec[:, j])
        if not xs:
            return np.empty(0), np.empty(0)
        return np.concatenate(xs), np.concatenate(ys)

    def to_dict(self) -> dict[str, Any]:
        return {"param": self.param, "values": list(map(float, self.values)),
                "outcomes": self.outcomes, "gait_periods": self.gait_periods,
                "speed_mps": self.speeds,
                "sections": [[dict(zip(SECTION_COORDS + ("gap_m",), map(float, row)))
                              for row in sec] for sec in self.sections]}


def brute_force(param: str, values: Sequence[float],
                config: Config | Mapping[str, Any] | None = None, *, n_last: int = 20,
                start: LimitCycle | None = None, follow: bool = False,
                **params: Any) -> BruteForce:
    """Plain runs at each value of ``param`` (config.run.t_end each), keeping the section states
    of the last ``n_last`` front steps of the walking runs.

    By default every run starts from the rest shape (Eq. 22), as the paper's Fig. 8 does. With
    ``follow=True`` each run starts where the previous one ended (its last front touchdown, the
    same section coordinates and gap on the new walker), so the diagram tracks one attractor and
    shows hysteresis; the first run starts from ``start`` (a LimitCycle) or the rest shape, and a
    run that does not walk hands the rest shape on.
    """
    base = as_config(config, params)
    out = BruteForce(param, np.asarray(values, dtype=float), [], [], [], [])
    first = (start.fixed_point, start.gap_m) if start is not None else None
    carry = first
    for v in out.values:
        try:
            cfg = with_param(base, param, float(v)).replace(output_rate=0.0)
            state = rest_state(cfg) if carry is None else section_state(*carry, cfg)
            traj = simulate(cfg, state=state)
        except ParameterError:
            out.sections.append(np.empty((0, 8)))
            out.outcomes.append("invalid")
            out.gait_periods.append(None)
            out.speeds.append(None)
            carry = None if follow else first
            continue
        walking = traj.outcome is Outcome.WALKING
        sec = traj.poincare()[-n_last:] if walking else np.empty((0, 8))
        out.sections.append(sec)
        out.outcomes.append(traj.outcome.value)
        out.gait_periods.append(traj.gait_period)
        out.speeds.append(traj.measures["speed_mps"])
        if follow:
            carry = (sec[-1, :N_SECTION].copy(), float(sec[-1, 7])) if walking else None
    return out


"""What a study optimises: objectives and constraints, parsed and checked, and their evaluation
for one design (in the workers), with the graded penalty of designs that fail.

Objectives (``--objective NAME:max`` or ``NAME:min``): any field of the run's summary
(:data:`spinewalk.summary.SUMMARY_FIELDS`: ``speed_mps``, ``step_period_s``, ...) and
derived measures (:data:`DERIVED`; ``paper_agreement`` grades a whole Fig. 4 sweep at the
design's parameters, for calibrating the paper's unstated choices, docs/reproduction/calibration.md):

- ``spectral_radius``: the largest modulus of the Floquet multipliers of the period-1 limit cycle
  found by Newton shooting from the run (docs/gait.md); below 1 the cycle is stable. Like ``gsn``,
  it is the cycle's on the plain slope, whatever terrain the design's other measures walk on.
- ``min_slope``: the smallest slope phi [rad] at which the design still walks: bisection on phi
  over (0, phi of the design] to ``MIN_SLOPE_TOL``, each probe a full run from Eq. 22 (assumes one
  threshold: a design that walks at phi walks at every steeper slope up to phi).
- ``mfpt``: the mean first-passage time [front steps] on the design's rough ground (its
  ``terrain``, ``terrain_sigma``, ...; docs/model.md, "Stochastic stability"): Monte Carlo over
  ``MFPT_RUNS`` terrains (``terrain_seed`` = 0, 1, ...), each capped at ``MFPT_STEPS`` front
  steps, the estimate S / F, or its 95 % lower bound S / 3.689 when no run failed. The same
  terrains for every design, so the value is a deterministic function of the design.
- ``sigma_mfpt``: the largest ``terrain_sigma`` [m] at which that MFPT estimate still reaches
  ``MFPT_TARGET`` steps: bisection over (0, ``SIGMA_MAX``] to ``SIGMA_TOL`` (assumes the MFPT
  falls as sigma grows); 0 when it misses the target even at ``SIGMA_TOL``.
- ``gsn``: the gait sensitivity norm of the design's period-1 cycle on the plain slope
  (dimensionless; docs/gait.md, Gait sensitivity); smaller: a gait that a bump disturbs less.
- ``robustness``: the fraction of ``N_PERTURBED`` perturbed starts that still walk. Each start is
  the paper's Eq. 22 with the four angular rates (both wheels, both rods) offset by
  ``PERTURBATION`` x 2 rad/s x u, u standard normal from a fixed seed (``PERTURBATION_SEED``):
  the same starts for every design, so the value is a deterministic function of the design.

Constraints (``--constraint``): ``walking`` (the run ends walking), ``no_lift_off`` (no stance
foot's normal force turns negative), ``stable`` (spectral radius < 1), or a bound on any
objective name: ``FIELD<=X`` / ``FIELD>=X`` (``step_period_s<=0.6``).

The graded penalty (docs/optimize.md): a design is *feasible* when it can be evaluated (valid
parameters, every objective defined: ``speed_mps`` is undefined unless it walks) and meets every
constraint; its values are the measures themselves. Otherwise each objective gets
``bound - shortfall`` (maximised) or ``bound + shortfall`` (minimised), where ``bound`` is the
worst value any feasible design can have (:data:`BOUNDS`, e.g. 0 m/s for a maximised speed) and
the shortfall in (0, 1] says how far the design got:

- it fell, stalled or diverged (or an objective is undefined): ``1 - progress / 2`` in [0.5, 1],
  with ``progress = (t_fail / t_end + n / (n + N_HALF)) / 2`` from the time it lasted and the
  front steps ``n`` it took; invalid parameters: 1;
- it walks but misses a constraint by ``v`` (in the constraint's units): ``v / (1 + v) / 2``
  in (0, 0.5).

So every failing design scores below every feasible one, and among failures the longer-lived,
the more-stepping and the nearly-feasible score better: the sampler can climb out of a region of
failures instead of facing a flat cliff.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..model.params import ParameterError, unknown_name
from ..summary import SUMMARY_FIELDS

DIRECTIONS = ("max", "min")
# Derived objectives: units, natural direction, description.
DERIVED: dict[str, tuple[str, str, str]] = {
    "spectral_radius": ("1", "min", "largest Floquet multiplier modulus of the period-1 limit "
                        "cycle on the plain slope (docs/gait.md); < 1: stable"),
    "min_slope": ("rad", "min", "smallest slope phi at which the design still walks "
                  "(bisection)"),
    "robustness": ("1", "max", "fraction of perturbed starts that still walk"),
    "mfpt": ("steps", "max", "mean first-passage time on the design's rough ground (Monte Carlo "
             "over MFPT_RUNS fixed terrains, MFPT_STEPS steps each)"),
    "sigma_mfpt": ("m", "max", "largest terrain_sigma at which the MFPT still reaches "
                   "MFPT_TARGET steps (bisection)"),
    "gsn": ("1", "min", "gait sensitivity norm of the period-1 cycle on the plain slope"),
    "paper_agreement": ("1", "max", "graded agreement (0..9) of the paper's Fig. 4 sweep at "
                        "these parameters (alpha x kappa, 252 runs of 40 s) with the paper's "
                        "Fig. 4 (spinewalk/studies/agreement.py); for calibrating readings"),
}
NUMERIC_FIELDS = tuple(f.name for f in SUMMARY_FIELDS if f.json in (int, float))
OBJECTIVE_NAMES = NUMERIC_FIELDS + tuple(DERIVED)
NAMED_CONSTRAINTS = ("walking", "no_lift_off", "stable")

MIN_SLOPE_TOL = 1e-3  # rad: bisection stops when the bracket is this narrow
MFPT_RUNS = 20  # Monte Carlo runs of the mfpt objective ...
MFPT_STEPS = 500  # ... each capped at this many front steps
MFPT_TARGET = 1e3  # sigma_mfpt: the MFPT [front steps] the walker must still reach ...
SIGMA_MAX = 0.2  # ... searched over (0, SIGMA_MAX] m ...
SIGMA_TOL = 2e-3  # ... to this bracket [m]
SIGMA_MFPT_STEPS = 2000  # sigma_mfpt's runs' cap (MFPT_RUNS x this: S can reach 20 x target)
N_PERTURBED = 8
PERTURBATION = 0.2  # relative size of the start-rate offsets (of the paper's 2 rad/s)
PERTURBATION_SEED = 0
N_HALF = 10  # front steps at which the step part of the progress is half-way
# Where no field bound exists: above (below) any value of a feasible design of this model.
FAR = 1e3
_NONNEG = ("t_end_s", "speed_mps", "step_period_s", "step_period_rear_s", "step_length_m",
           "gait_period", "n_steps_front", "n_steps_rear", "impact_loss_J", "damping_loss_J",
           "spectral_radius")
#: The range of each objective over feasible designs: a failed design scores beyond it.
BOUNDS: dict[str, tuple[float, float]] = {
    **{name: (-FAR, FAR) for name in OBJECTIVE_NAMES},
    **{name: (0.0, FAR) for name in _NONNEG},
    "phase_lag": (-1.0, 1.0),
    "robustness": (0.0, 1.0),
    "min_slope": (0.0, math.pi / 2),
    "mfpt": (0.0, FAR * 1e3),
    "sigma_mfpt": (0.0, SIGMA_MAX),
    "gsn": (0.0, FAR),
    "paper_agreement": (0.0, 9.0),
}


@dataclass(frozen=True)
class Objective:
    """One objective: a measure and whether it is maximised or minimised."""

    name: str
    direction: str  # "max" or "min"

    def spec(self) -> str:
        return f"{self.name}:{self.direction}"

    def penalty(self, shortfall: float) -> float:
        """The value of a design that fails by ``shortfall`` (in (0, 1])."""
        lo, hi = BOUNDS[self.name]
        return lo - shortfall if self.direction == "max" else hi + shortfall


@dataclass(frozen=True)
class Constraint:
    """``walking``, ``no_lift_off``, ``stable``, or ``name <= bound`` / ``name >= bound``."""

    name: str
    op: str = ""  # "<=", ">=" or "" for the named constraints
    bound: float = 0.0

    def spec(self) -> str:
        return self.name if not self.op else f"{self.name}{self.op}{self.bound:g}"


def parse_objective(text: str) -> Objective:
    """``speed_mps:max``; the derived objectives may omit the direction (their natural one)."""
    name, _, direction = text.strip().partition(":")
    name, direction = name.strip(), direction.strip().lower()
    if name not in OBJECTIVE_NAMES:
        close = unknown_name(name, list(OBJECTIVE_NAMES)).replace("unknown parameter",
                                                                   "unknown objective")
        raise ParameterError(f"{close} (--objective takes a summary field or a derived measure, "
                             f"with :max or :min)")
    if not direction:
        if name not in DERIVED:
            raise ParameterError(f"--objective '{text}': say :max or :min, e.g. {name}:max")
        direction = DERIVED[name][1]
    if direction not in DIRECTIONS:
        raise ParameterError(f"--objective '{text}': the direction must be max or min, got "
                             f"'{direction}'")
    return Objective(name, direction)


_BOUND = re.compile(r"^\s*(\w+)\s*(<=|>=)\s*(\S+)\s*$")


def parse_constraint(text: str) -> Constraint:
    """``walking``, ``no_lift_off``, ``stable``, ``FIELD<=X`` or ``FIELD>=X``."""
    word = text.strip()
    if word in NAMED_CONSTRAINTS:
        return Constraint(word)
    m = _BOUND.match(text)
    if m is None:
        raise ParameterError(f"unknown constraint '{text}' (known: {', '.join(NAMED_CONSTRAINTS)}"
                             f", or NAME<=X / NAME>=X with NAME an objective name)")
    name, op, raw = m.groups()
    if name not in OBJECTIVE_NAMES:
        raise ParameterError(unknown_name(name, list(OBJECTIVE_NAMES)).replace(
            "unknown parameter", "unknown measure") + f" (in --constraint '{text}')")
    try:
        bound = float(raw)
    except ValueError:
        raise ParameterError(f"--constraint '{text}': '{raw}' is not a number") from None
    if not math.isfinite(bound):
        raise ParameterError(f"--constraint '{text}': the bound must be finite")
    return Constraint(name, op, bound)


def make_objectives(objectives: Sequence[str | Objective]) -> tuple[Objective, ...]:
    out = tuple(o if isinstance(o, Objective) else parse_objective(o) for o in objectives)
    if not out:
        raise ParameterError("give at least one --objective NAME:max|min, e.g. speed_mps:max")
    names = [o.name for o in out]
    if len(set(names)) != len(names):
        raise ParameterError("an objective is given twice")
    return out


def make_constraints(constraints: Sequence[str | Constraint]) -> tuple[Constraint, ...]:
    return tuple(c if isinstance(c, Constraint) else parse_constraint(c) for c in constraints)


# ---- evaluation (in the workers) --------------------------------------------------------------


@dataclass(frozen=True)
class Plan:
    """What to compute for each design: objectives and constraints (picklable, sent to workers)."""

    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...] = ()

    def needs(self, name: str) -> bool:
        return any(o.name == name for o in self.objectives) or any(
            c.name == name for c in self.constraints)


def evaluate(base: Mapping[str, Any], params: Mapping[str, Any], plan: Plan) -> dict[str, Any]:
    """One design's objective values and what happened, JSON-ready (runs in a worker).

    Keys: ``values`` (one per objective, penalties for an infeasible design), ``feasible``,
    ``outcome``, ``cause``, ``t_final_s``, ``n_steps_front``, ``shortfall``, ``measures`` (the
    raw measures, None where undefined). Raises only for a bug or an interrupt.
    """
    from ..model.params import make_config
    from ..simulate import simulate

    try:
        # Summaries only, as in sweeps: no time series unless output_rate is given (it changes
        # no measure, and the series costs about a quarter of a 40 s run).
        config = make_config(**{"output_rate": 0.0, **base}, **params)
        traj = simulate(config)
    except ParameterError as err:
        return _result(plan, {}, "invalid", str(err), 0.0, 0, 1.0, [])
    summary = traj.summary()
    walking = summary["outcome"] == "walking"
    measures: dict[str, Any] = {name: summary[name] for name in NUMERIC_FIELDS}
    if plan.needs("spectral_radius") or plan.needs("stable"):
        measures["spectral_radius"] = _spectral_radius(config) if walking else None
    if plan.needs("min_slope"):
        measures["min_slope"] = _min_slope(config) if walking else None
    if plan.needs("robustness"):
        measures["robustness"] = _robustness(config)
    if plan.needs("mfpt"):  # defined whether or not the design walks on the plain slope
        measures["mfpt"] = _mfpt(config, MFPT_STEPS)
    if plan.needs("sigma_mfpt"):
        measures["sigma_mfpt"] = _sigma_mfpt(config)
    if plan.needs("gsn"):
        measures["gsn"] = _gsn(config) if walking else None
    if plan.needs("paper_agreement"):  # defined whether or not this one design walks
        from ..studies.calibration import fig4_measures

        measures.update(fig4_measures({**base, **params}))
    t_final, n = float(summary["t_end_s"]), int(summary["n_steps_front"])
    progress = (t_final / config.run.t_end + n / (n + N_HALF)) / 2
    fail_shortfall = 1 - progress / 2
    undefined = [o.name for o in plan.objectives if not _finite(measures.get(o.name))]
    violations = [_violation(c, measures, walking, summary) for c in plan.constraints]
    if (undefined or any(v is None for v in violations)) and not walking:
        shortfall = fail_shortfall
    elif undefined or any(v is None for v in violations):
        shortfall = 0.5  # walks, but a measure it needs has no value (no limit cycle found)
    elif any(v > 0 for v in violations):
        total = sum(violations)
        shortfall = total / (1 + total) / 2
    else:
        shortfall = 0.0
    return _result(plan, measures, summary["outcome"], summary["cause"], t_final, n, shortfall,
                   violations)


def _result(plan: Plan, measures: dict[str, Any], outcome: str, cause: str, t_final: float,
            n: int, shortfall: float, violations: list) -> dict[str, Any]:
    feasible = shortfall == 0.0
    values = [float(measures[o.name]) if feasible else o.penalty(shortfall)
              for o in plan.objectives]
    return {"values": values, "feasible": feasible, "outcome": outcome, "cause": cause,
            "t_final_s": t_final, "n_steps_front": n, "shortfall": shortfall,
            "violations": violations, "measures": measures}


def _finite(value: Any) -> bool:
    return value is not None and isinstance(value, (int, float)) and math.isfinite(value)


def _violation(c: Constraint, measures: dict[str, Any], walking: bool,
               summary: dict[str, Any]) -> float | None:
    """How far the design misses ``c`` (0: met; None: the measure is undefined)."""
    if c.name == "walking":
        return 0.0 if walking else None
    if c.name == "no_lift_off":
        return max(0.0, -float(summary["min_normal_force_N"]))
    if c.name == "stable":
        rho = measures.get("spectral_radius")
        return None if not _finite(rho) else max(0.0, rho - 1.0)
    value = measures.get(c.name)
    if not _finite(value):
        return None
    return max(0.0, value - c.bound) if c.op == "<=" else max(0.0, c.bound - value)


def _spectral_radius(config) -> float | None:
    from ..analysis.cycles import limit_cycle
    from ..analysis.section import GaitError

    try:
        return float(limit_cycle(config.on_plain_slope()).spectral_radius)
    except GaitError:
        return None


def _walks(config, state=None) -> bool:
    from ..simulate import simulate

    try:
        return simulate(config, state=state).outcome.value == "walking"
    except ParameterError:
        return False


def _min_slope(config) -> float:
    """Bisection on phi over (0, phi]: the design walks at hi, not at lo (phi = 0 has no energy
    to walk on)."""
    lo, hi = 0.0, float(config.walker.phi)
    while hi - lo > MIN_SLOPE_TOL:
        mid = (lo + hi) / 2
        if _walks(config.replace(phi=mid)):
            hi = mid
        else:
            lo = mid
    return hi


def perturbed_starts(config) -> list:
    """The ``N_PERTURBED`` start States of ``robustness`` (see the module doc)."""
    import numpy as np

    from ..model.geometry import State, rest_state

    rng = np.random.default_rng(PERTURBATION_SEED)
    base = rest_state(config)
    starts = []
    for _ in range(N_PERTURBED):
        qd = base.qdot.copy()
        for i in (2, 3, 6, 7):  # dtheta_r, dgamma_r, dtheta_f, dgamma_f
            qd[i] += PERTURBATION * 2.0 * rng.standard_normal()
        starts.append(State(base.q.copy(), qd))
    return starts


def _mfpt(config, max_steps: int) -> float:
    """The mfpt objective (module doc): in this process, on MFPT_RUNS fixed terrains."""
    from ..analysis.mfpt import mfpt

    e = mfpt(config, runs=MFPT_RUNS, max_steps=max_steps, seed=0, workers=1).estimate
    return float(e.mfpt_steps if e.mfpt_steps is not None else e.mfpt_lower)


def _sigma_mfpt(config) -> float:
    """Bisection on terrain_sigma over (0, SIGMA_MAX] for the MFPT reaching MFPT_TARGET."""
    lo, hi = 0.0, SIGMA_MAX
    if _mfpt(config.replace(terrain_sigma=hi), SIGMA_MFPT_STEPS) >= MFPT_TARGET:
        return hi
    while hi - lo > SIGMA_TOL:
        mid = (lo + hi) / 2
        if _mfpt(config.replace(terrain_sigma=mid), SIGMA_MFPT_STEPS) >= MFPT_TARGET:
            lo = mid
        else:
            hi = mid
    return lo


def _gsn(config) -> float | None:
    from ..analysis.section import GaitError
    from ..analysis.sensitivity import gait_sensitivity

    try:
        return float(gait_sensitivity(config.on_plain_slope()).gsn)
    except (GaitError, ParameterError):
        return None


def check_plan(plan: Plan, base: Mapping[str, Any], space_names: Sequence[str]) -> None:
    """ParameterError before any trial for a plan the designs cannot meet: ``mfpt`` on a plain
    slope (no terrain_sigma in the base or the space, no terrain_file)."""
    if plan.needs("mfpt") and not ("terrain_sigma" in space_names or "terrain_file" in base
                                   or float(base.get("terrain_sigma", 0.0) or 0.0) > 0):
        raise ParameterError("the mfpt objective needs rough ground: give the designs a "
                             "terrain, e.g. --set terrain_sigma=0.03 (docs/model.md, Uneven "
                             "ground)")


def _robustness(config) -> float:
    return sum(_walks(config, s) for s in perturbed_starts(config)) / N_PERTURBED


__all__ = ["BOUNDS", "DERIVED", "DIRECTIONS", "MFPT_RUNS", "MFPT_STEPS", "MFPT_TARGET",
           "MIN_SLOPE_TOL", "NAMED_CONSTRAINTS", "N_HALF", "N_PERTURBED", "NUMERIC_FIELDS",
           "OBJECTIVE_NAMES", "PERTURBATION", "PERTURBATION_SEED", "SIGMA_MAX", "SIGMA_TOL",
           "Constraint", "Objective", "Plan", "check_plan", "evaluate", "make_constraints",
           "make_objectives", "parse_constraint", "parse_objective", "perturbed_starts"]

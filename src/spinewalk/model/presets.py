"""Presets: named, documented sets of parameters (``--preset NAME``, :func:`preset`).

A preset is a starting point, not a mode: it sets some docs/model.md parameters and every other
one keeps its default. Explicit values win over it: on the command line ``--config`` and then
``--set`` and the named flags are applied on top of the preset; in Python
``simulate(preset("NAME"), k=200)``.

Each preset records where its values come from, so that a reader can tell a measured result
(a calibration, an optimisation, with its command) from a choice.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from .params import FIELDS, Config, ParameterError, make_config, unknown_name


@dataclass(frozen=True)
class Preset:
    """A named set of parameters (docs/model.md names) with what it is and where it comes from."""

    name: str
    summary: str  # one line: what the preset is for
    source: str  # where its values come from (a document, a command)
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [k for k in self.params if k not in FIELDS]
        if unknown:  # a preset naming a parameter that does not exist is a bug, found at import
            raise ValueError(f"preset {self.name!r}: " + unknown_name(unknown[0], list(FIELDS)))
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    def config(self, **overrides: Any) -> Config:
        """The checked Config of this preset, with ``overrides`` (docs/model.md names) on top."""
        return make_config(**{**self.params, **overrides})


PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("model", "docs/model.md's defaults: the paper's Table I and the project's documented "
           "choices for what the paper leaves open (the default everywhere)",
           "docs/model.md, Parameters", {}),
    Preset("level-walker", "walks on level ground (phi = 0) by driving the spine's cables with "
           "the phase controller: 0.687 m/s at a mechanical cost of transport of 0.108, "
           "period-1, no foot lifts off (docs/active.md)",
           "spinewalk optimize, study level-ground-no-lift-off, trial 720 (NSGA-II over N, the "
           "spine's shape and the four strokes; docs/active.md has the command)",
           {"phi": 0.0, "N": 23, "alpha": 136.64172675292036, "kappa": 0.8719973122162659,
            "controller": "phase", "t_ramp": 0.3,
            "A_top": 0.007097521685580574, "A_front": 0.0015620567523648293,
            "A_bottom": 0.011581353951849525, "A_rear": 0.0063002588094121376,
            "psi_top": 2.2291170495652914, "psi_front": 3.649911109120623,
            "psi_bottom": 5.170420321095165, "psi_rear": 4.966181329488219}),
    Preset("level-walker-hinge", "walks on level ground (phi = 0) driven by a torque between "
           "each rod and its wheel (docs/model.md, Hinge torques), phase controller: 0.606 m/s "
           "at a mechanical cost of transport of 0.043, period-1, stable, no foot lifts off "
           "(docs/active.md, hinge torques against cable strokes)",
           "spinewalk optimize, study level-ground-hinge-no-lift-off in docs/active/hinge.db, "
           "trial 724 (NSGA-II over N, the spine's shape and the two torques; docs/active.md "
           "has the command)",
           {"phi": 0.0, "N": 24, "alpha": 148.6225005210509, "kappa": 0.6612422660650978,
            "controller": "phase", "t_ramp": 0.3,
            "T_rear": 0.9668831649204801, "T_front": 0.09351962058807572,
            "psi_T_rear": 5.688167065605118, "psi_T_front": 4.926305450238038}),
    Preset("level-efficient", "walks on level ground (phi = 0) with 16 legs, driven by the "
           "hinge torques with the phase controller, on a softer and less damped spine than "
           "the paper's: 0.534 m/s at a mechanical cost of transport of 0.030, period-1, "
           "stable, no foot lifts off (docs/active.md, an efficient level walker)",
           "spinewalk optimize, study level-efficient-hinge, trial 902 (TPE, seed 1, 1000 "
           "trials: the lowest cot at >= 0.5 m/s over N <= 16, the spine's shape, k, c and the "
           "two torques; bench/level_efficient.py reruns it, docs/active.md has the command)",
           {"phi": 0.0, "N": 16, "alpha": 145.67647789208746, "kappa": 0.8323096004036632,
            "k": 424.4405664669858, "c": 1.7983600331042968,
            "controller": "phase", "t_ramp": 0.3,
            "T_rear": -0.536789759164013, "T_front": -0.09700856626223499,
            "psi_T_rear": 1.9106146869450367, "psi_T_front": 3.4567388631015468}),
    Preset("paper-fit", "the reading of the paper's unstated choices that agrees with the most "
           "of its claims: 5 of 14 (graded Fig. 4 agreement 4.38 of 9; "
           "docs/reproduction/calibration.md)",
           "spinewalk optimize over the readings of studies/calibration.py, study "
           "fig4-readings-random, trial 3 (random sampler, seed 12; objective paper_agreement); "
           "of the best 8 of 679 readings by score, the one with the most claims agreeing",
           {"N": 9, "m_l": 0.3906443002779563, "l_c": 1.493193424473982,
            "I_l": 0.011699252355827831, "a": 0.08663372127250653, "natural_length": "balance",
            "prestress": 18.525954789093838, "cable": "tension_only", "stop_on_lift_off": True,
            "stall_time": 3.7963431416387756}),
)}
DEFAULT = "model"


def get_preset(name: str) -> Preset:
    """The preset called ``name``; a ParameterError naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(unknown_name(name, list(PRESETS), what="preset")) from None


def preset(name: str, **overrides: Any) -> Config:
    """The checked :class:`Config` of preset ``name`` with ``overrides`` on top:
    ``simulate(preset("model", alpha=140))``; ``spinewalk presets`` lists them."""
    return get_preset(name).config(**overrides)

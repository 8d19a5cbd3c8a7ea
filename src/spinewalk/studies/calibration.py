"""Calibration against the paper: the readings of what it leaves open, and how well a reading
reproduces its Fig. 4 (docs/reproduction/calibration.md).

A *reading* is a set of values for the parameters the paper does not give (N, the rod's mass and
inertia, the lower cable point, the cables' natural lengths and law, what counts as each failure:
tipping with or without a foot lifting off, cessation as no step for a time or a step too slow).
:data:`READINGS` is the search space a careful reader could defend, in ``spinewalk optimize
--param`` syntax; :func:`fig4_measures` runs the paper's full Fig. 4 grid (alpha 90..175 deg x
kappa 1/15..14/15, 252 runs of 40 s) for one reading and grades it with
:func:`.agreement.fig4_agreement`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .agreement import FEATURES, agreement_score, fig4_agreement
from .paper import Plan
from .schema import WALKING

#: The readings' search space (``spinewalk optimize --param`` specs), with why each range:
READINGS: dict[str, str] = {
    # Legs per wheel: the paper's figures show 8; 6..12 walk on phi = 0.1 (pi/N >= phi).
    "N": "6:12:int",
    # Rod mass: the paper gives only the hub's 0.5 kg; 0.1..3 kg spans light to heavy spines.
    "m_l": "0.1:3:log",
    # Hub to the rod's centre of mass: anywhere on the rod (uniform rod: L/2 = 0.75 m).
    "l_c": "0.1:1.5",
    # Rod inertia about its centre of mass (uniform 0.5 kg rod: 0.094 kg m^2).
    "I_l": "0.005:0.6:log",
    # Lower cable point: below the lowest crossing of the grid (kappa = 1/15: d = 0.1 m).
    "a": "0:0.09",
    # The cables' natural lengths: rest shape, or balancing gravity; with a prestress on top.
    "natural_length": "rest_shape,balance",
    "prestress": "0:40",
    # The cable law: the paper's spring-damper can push; a real cable cannot.
    "cable": "linear,tension_only",
    # "Tip forward or backward": a rod's top on the ground only, or also a foot lifting off.
    "stop_on_lift_off": "false,true",
    # "Cessation of locomotion": no forward step for this long [s],
    "stall_time": "0.5:5",
    # or a step slower on average than this [m/s] (0: off): up to 57 % of the slowest
    # walking cell of the model's Fig. 4 (0.70 m/s; median 0.83).
    "stall_speed": "0:0.4",
}


def fig4_measures(params: Mapping[str, Any], *, quick: bool = False) -> dict[str, Any]:
    """The Fig. 4 sweep of one reading (``params``: docs/model.md names, alpha and kappa swept),
    run in this process, graded: ``paper_agreement`` (0..9) and one ``agreement_<feature>`` per
    feature of :mod:`.agreement`, plus the share of cells that walk."""
    from .sweep import run_sweep  # xarray and the kernels: in the worker, on first use

    plan = Plan.make(quick)
    ds = run_sweep({"alpha": plan.alpha, "kappa": plan.kappa}, dict(params), workers=1).load()
    features = fig4_agreement(ds)
    out: dict[str, Any] = {"paper_agreement": agreement_score(features)}
    out.update({f"agreement_{name}": features[name] for name in FEATURES})
    out["walking_share"] = float((ds["outcome"].values == WALKING).mean())
    return out

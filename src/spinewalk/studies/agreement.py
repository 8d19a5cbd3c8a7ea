"""A graded paper-agreement score of a Fig. 4 sweep: how close a reading comes to the paper.

The claims of :mod:`.claims` give all-or-nothing verdicts for report.md. A search over the
paper's unstated choices (docs/reproduction/calibration.md) needs a number that improves a little
with each step toward the paper, so that an optimiser can climb it. :func:`fig4_agreement` grades
the features of the paper's Fig. 4 that the claims check, each in [0, 1]:

- ``collapse_upper_middle``, ``stop_bottom_right``, ``tip_bottom_left``: the fraction of that
  third of the grid (alpha in thirds bottom / middle / upper, kappa in thirds left / middle /
  right, as :func:`.claims.regions`) whose outcome is the paper's failure there. What counts as
  "tipping" and as "cessation of locomotion" is a reading: by default tipping is ``fell`` (a rod's
  top reached the ground) or ``lifted_off`` (a stance foot left the ground, with
  ``stop_on_lift_off``), cessation is ``stalled``.
- ``rest_walking``: the fraction of the other six thirds that walks.
- ``peak_135``, ``peak_150``, ``valley_120``: how much the cell nearest the paper's point stands
  out from its 8 neighbours, ``margin = v - max(neighbours)`` for a peak (``min(neighbours) - v``
  for the valley), mapped to ``1 / (1 + exp(-margin / SPEED_SCALE))``: 0.5 when the cell ties its
  best neighbour, above 0.5 for a strict extremum, toward 0 when a neighbour is far faster
  (slower). A cell that does not walk scores 0; walking neighbours only are compared, and a cell
  with none scores 0.5.
- ``gait_best`` (period 1 at 150 deg / 80 %) and ``gait_valley`` (period 2 at 120 deg / 60 %):
  1 or 0, from the stored gait period.

:func:`agreement_score` is their sum (0..9), the number a calibration maximises; the features
are returned too, so that a report can say which ones a reading gets.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import xarray as xr

from ..model.outcomes import Outcome
from .claims import CESSATION, COLLAPSE, TIP, _index, _neighbours, _speed_grid, regions
from .paper import PAPER_BEST, PAPER_PEAKS, PAPER_VALLEY
from .schema import WALKING

SPEED_SCALE = 0.01  # m/s: a neighbour 1 cm/s faster than a "peak" brings its grade to 0.27
FAILURE_THIRDS = {"collapse_upper_middle": "upper-middle", "stop_bottom_right": "bottom-right",
                  "tip_bottom_left": "bottom-left"}
FEATURES = (*FAILURE_THIRDS, "rest_walking", "peak_135", "peak_150", "valley_120", "gait_best",
            "gait_valley")


def _grid(ds: xr.Dataset, name: str) -> np.ndarray:
    return ds[name].transpose("alpha", "kappa").values


def _fraction(codes: np.ndarray, outcomes: Iterable[Outcome]) -> float:
    wanted = [o.code for o in outcomes]
    return float(np.isin(codes, wanted).mean()) if codes.size else 0.0


def extremum_grade(speed: np.ndarray, i: int, j: int, peak: bool) -> float:
    """How far cell (i, j) of a speed grid (NaN where not walking) stands out from its 8
    neighbours, as a logistic grade in (0, 1); 0 when the cell does not walk."""
    v = speed[i, j]
    if not np.isfinite(v):
        return 0.0
    near = _neighbours(speed, i, j)
    near = near[np.isfinite(near)]
    if near.size == 0:
        return 0.5
    margin = v - near.max() if peak else near.min() - v
    return 1.0 / (1.0 + math.exp(-margin / SPEED_SCALE))


def fig4_agreement(ds: xr.Dataset, tip: Iterable[Outcome] = TIP,
                   cessation: Iterable[Outcome] = CESSATION) -> dict[str, float]:
    """The graded features of the module doc, each in [0, 1], for a sweep over alpha x kappa
    holding ``outcome``, ``speed_mps`` and ``gait_period``."""
    outcome = _grid(ds, "outcome")
    speed = _speed_grid(ds)
    period = _grid(ds, "gait_period")
    thirds = regions(ds)
    expected = {"upper-middle": COLLAPSE, "bottom-right": tuple(cessation),
                "bottom-left": tuple(tip)}
    out = {name: _fraction(outcome[thirds[third]], expected[third])
           for name, third in FAILURE_THIRDS.items()}
    rest = np.concatenate([outcome[sl].ravel() for name, sl in thirds.items()
                           if name not in expected])
    out["rest_walking"] = float(np.mean(rest == WALKING)) if rest.size else 0.0
    for name, point, peak in (("peak_135", PAPER_PEAKS[0], True), ("peak_150", PAPER_PEAKS[1], True),
                              ("valley_120", PAPER_VALLEY, False)):
        out[name] = extremum_grade(speed, *_index(ds, *point), peak)
    for name, point, n in (("gait_best", PAPER_BEST, 1), ("gait_valley", PAPER_VALLEY, 2)):
        i, j = _index(ds, *point)
        out[name] = float(outcome[i, j] == WALKING and period[i, j] == n)
    return out


def agreement_score(features: dict[str, float]) -> float:
    """The sum of the graded features (0..9): what a calibration maximises."""
    return float(sum(features[name] for name in FEATURES))

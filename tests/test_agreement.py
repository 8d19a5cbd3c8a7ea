"""The graded paper-agreement score (spinewalk.studies.agreement) on hand-made Fig. 4 grids whose
answers are known by construction: a grid drawn as the paper describes it scores every feature,
a uniform walking plane scores only what it really has, and each grade moves the right way."""

import numpy as np
import xarray as xr

from spinewalk.model.outcomes import Outcome
from spinewalk.studies.agreement import (
    FEATURES,
    SPEED_SCALE,
    agreement_score,
    extremum_grade,
    fig4_agreement,
)
from spinewalk.studies.paper import PAPER_BEST, PAPER_PEAKS, PAPER_VALLEY, Plan
from spinewalk.studies.schema import WALKING

PLAN = Plan.make(quick=False)
A, K = np.array(PLAN.alpha), np.array(PLAN.kappa)


def grid(outcome, speed, period) -> xr.Dataset:
    dims = ("alpha", "kappa")
    return xr.Dataset({"outcome": (dims, outcome), "speed_mps": (dims, speed),
                       "gait_period": (dims, period)}, coords={"alpha": A, "kappa": K})


def cell(point):
    return int(np.argmin(np.abs(A - point[0]))), int(np.argmin(np.abs(K - point[1])))


def paper_like() -> xr.Dataset:
    """The paper's Fig. 4 as its text describes it: failures in three thirds, bumps at the peaks,
    a dip at the valley, period 1 at the best point and period 2 in the valley."""
    n, m = A.size, K.size
    outcome = np.full((n, m), WALKING)
    outcome[12:, 5:9] = Outcome.COLLAPSED.code  # upper-middle third: rows 12.., columns 5..8
    outcome[:6, 9:] = Outcome.STALLED.code  # bottom-right
    outcome[:6, :5] = Outcome.FELL.code  # bottom-left
    speed = np.full((n, m), 0.8)
    period = np.ones((n, m), dtype=int)
    for point, bump in ((PAPER_PEAKS[0], 0.05), (PAPER_PEAKS[1], 0.05), (PAPER_VALLEY, -0.05)):
        i, j = cell(point)
        outcome[i, j] = WALKING  # the paper's points walk
        speed[i, j] += bump
    i, j = cell(PAPER_VALLEY)
    period[i, j] = 2
    return grid(outcome, speed, period)


def test_the_paper_as_described_scores_near_full_marks():
    """Every failure third is all the paper's failure and the rest all walks (fractions 1); the
    extrema stand 5 cm/s = 5 SPEED_SCALE out (logistic 0.993); both gaits match."""
    ds = paper_like()
    f = fig4_agreement(ds)
    assert set(f) == set(FEATURES)
    for name in ("collapse_upper_middle", "stop_bottom_right", "tip_bottom_left"):
        assert f[name] > 0.9  # the three thirds hold none of the paper's points
    assert f["rest_walking"] == 1.0
    for name in ("peak_135", "peak_150", "valley_120"):
        assert abs(f[name] - 1 / (1 + np.exp(-5))) < 1e-12
    assert f["gait_best"] == 1.0 and f["gait_valley"] == 1.0
    assert agreement_score(f) > 8.97  # 9 features: 6 at 1, 3 at 0.993


def test_a_walking_plane_scores_only_its_walking():
    """Uniform speed, all walking, period 1: no failure third, extrema tie their neighbours
    (grade exactly 0.5), the best point is period-1, the valley is not period-2."""
    n, m = A.size, K.size
    f = fig4_agreement(grid(np.full((n, m), WALKING), np.full((n, m), 0.8),
                            np.ones((n, m), dtype=int)))
    assert f["collapse_upper_middle"] == f["stop_bottom_right"] == f["tip_bottom_left"] == 0.0
    assert f["rest_walking"] == 1.0
    assert f["peak_135"] == f["peak_150"] == f["valley_120"] == 0.5
    assert f["gait_best"] == 1.0 and f["gait_valley"] == 0.0
    assert agreement_score(f) == 1.0 + 1.5 + 1.0


def test_extremum_grade_is_monotone_in_the_margin_and_zero_off_the_walking_set():
    """The grade rises with the cell's margin over its best neighbour, is 0.5 at a tie and 0 for
    a cell that does not walk; a cell on the border compares only its existing neighbours."""
    speed = np.full((5, 5), 1.0)
    grades = []
    for margin in (-0.05, -0.01, 0.0, 0.01, 0.05):
        speed[2, 2] = 1.0 + margin
        grades.append(extremum_grade(speed, 2, 2, peak=True))
    assert np.all(np.diff(grades) > 0) and grades[2] == 0.5
    assert abs(grades[3] - 1 / (1 + np.exp(-0.01 / SPEED_SCALE))) < 1e-12
    speed[0, 0] = 0.9
    assert extremum_grade(speed, 0, 0, peak=False) > 0.99  # a corner: 3 neighbours, all faster
    speed[2, 2] = np.nan
    assert extremum_grade(speed, 2, 2, peak=True) == 0.0


def test_the_tipping_reading_decides_what_counts_in_the_bottom_left():
    """Lift-off counts as tipping by default; with tip=(fell,) only falls do."""
    ds = paper_like()
    ds["outcome"].values[:6, :5] = Outcome.LIFTED_OFF.code
    i, j = cell(PAPER_BEST)
    assert fig4_agreement(ds)["tip_bottom_left"] > 0.9
    assert fig4_agreement(ds, tip=(Outcome.FELL,))["tip_bottom_left"] == 0.0
    assert ds["outcome"].values[i, j] == WALKING

"""``spinewalk reproduce --quick``: every figure, the report, and claims that follow the data."""

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from spinewalk import _kernel as K
from spinewalk.cli import app
from spinewalk.studies import reproduce as R
from spinewalk.studies import sweep as S


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    res = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    return out


def test_quick_reproduction_writes_every_figure_and_the_report(quick):
    for name in ("fig4_speed.png", "fig5_phase_plane.png", "fig6_fastest.png", "fig7_slowest.png",
                 "fig8_mass_ratio.png", "walker_fastest.gif", "report.md"):
        assert (quick / name).stat().st_size > 5_000, name
    report = (quick / "report.md").read_text()
    for topic in ("Fig. 4 peak", "Fig. 4 valley", "failures, upper-middle",
                  "failures, bottom-right", "failures, bottom-left", "gait at the best point",
                  "gait in the valley", "period doubling at k = 200", "lighter leg",
                  "Every parameter used", "| `k` | 500 |"):
        assert topic in report, topic
    for name in ("fig4_speed.png", "fig8_mass_ratio.png", "walker_fastest.gif"):
        assert f"]({name})" in report


def test_report_numbers_are_the_stores(quick):
    fig4 = S.open_sweep(quick / "fig4-quick.zarr").load()
    assert S.pending_points(fig4) == 0
    plan = R.Plan.make(True)
    assert fig4["alpha"].values.tolist() == plan.alpha
    best = S.best_point(fig4)
    report = (quick / "report.md").read_text()
    assert f"Fastest cell: **{best['speed_mps']:.4f} m/s** at alpha = {best['alpha']:g}" in report
    fig8 = S.open_sweep(quick / "fig8-quick.zarr").load()
    assert fig8["k"].values.tolist() == list(R.FIG8_K)
    np.testing.assert_allclose(0.5 / fig8["m_l"].values, plan.ratios)
    base = S.sweep_of_store(quick / "fig8-quick.zarr").base
    assert base["alpha"] == 150.0 and base["kappa"] == 0.8 and base["I_l"] is None


def test_a_second_run_resumes_the_stores(quick):
    ds = S.run_sweep({"alpha": R.Plan.make(True).alpha, "kappa": R.Plan.make(True).kappa},
                     store=quick / "fig4-quick.zarr", workers=1)
    assert ds.attrs["points_computed_now"] == 0


def _grid(speeds, outcome=None):
    speeds = np.asarray(speeds, float)
    a = [100.0, 110.0, 120.0][:speeds.shape[0]]
    k = [0.2, 0.4, 0.6][:speeds.shape[1]]
    out = np.zeros(speeds.shape, "i1") if outcome is None else np.asarray(outcome, "i1")
    cause = np.where(out == S.WALKING, -1, K.G_COLLAPSE).astype("i1")  # t_end, or a collapse
    return xr.Dataset({"speed_mps": (("alpha", "kappa"), speeds),
                       "outcome": (("alpha", "kappa"), out),
                       "cause": (("alpha", "kappa"), cause)},
                      coords={"alpha": a, "kappa": k})


def test_peak_and_valley_verdicts_follow_the_numbers():
    peak = _grid([[1, 1, 1], [1, 2, 1], [1, 1, 1]])
    assert R.claim_extremum(peak, (110.0, 0.4), True).verdict == "agrees"
    assert R.claim_extremum(peak, (110.0, 0.4), False).verdict == "differs"
    # A local minimum, but three cells elsewhere are slower: not in the slowest quarter.
    dip = _grid([[2, 3, 3], [3, 3, 3], [1, 1, 1]])
    assert R.claim_extremum(dip, (100.0, 0.2), False).verdict == "partly"
    # A corner that is the global maximum: a local one too (only 3 neighbours).
    corner = _grid([[3, 1, 1], [1, 2, 1], [1, 1, 1]])
    claim = R.claim_extremum(corner, (100.0, 0.2), True)
    assert claim.verdict == "agrees" and "1st fastest of 9" in claim.ours
    collapsed = S.OUTCOMES.index("collapsed")
    failed = _grid([[1, 1, 1], [1, 2, 1], [1, 1, 1]], [[0, 0, 0], [0, collapsed, 0], [0, 0, 0]])
    claim = R.claim_extremum(failed, (110.0, 0.4), True)
    assert claim.verdict == "differs" and "does not walk (collapsed)" in claim.ours


def test_failure_regions_are_thirds_of_the_grid():
    ds = _grid(np.ones((3, 3)))
    reg = R.regions(ds)
    assert reg["upper-middle"] == (slice(2, 3), slice(1, 2))
    assert reg["bottom-left"] == (slice(0, 1), slice(0, 1))
    fell = S.OUTCOMES.index("fell")
    ds = _grid(np.ones((3, 3)), [[fell, 0, 0], [0, 0, 0], [0, 0, 0]])
    verdicts = {c.topic: c.verdict for c in R.claim_failures(ds)}
    assert verdicts["failures, bottom-left of Fig. 4(b)"] == "agrees"
    assert verdicts["failures, bottom-right of Fig. 4(b)"] == "differs"

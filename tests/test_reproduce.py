"""``spinewalk reproduce --quick``: every figure, the report, and claims that follow the data."""

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from helpers import assert_png, gif_frames, png_size
from spinewalk import _kernel as K
from spinewalk.cli import app
from spinewalk.model.params import SECTIONS, Config
from spinewalk.studies import reproduce as R
from spinewalk.studies import sweep as S


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    res = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.slow
def test_quick_reproduction_writes_every_figure_and_the_report(quick):
    """Each figure is an image of the size its code draws (Fig. 4 19 x 7.5 in, Fig. 6/7 9.5 x 6 in,
    Fig. 8 8 x 11 in, all at 120 dpi; Fig. 5 cropped to its content) with something on it, and the
    GIF holds the last 1.5 s at 8 frames per second of a 200 Hz series: 300 / 25 + 1 = 13 frames
    of 6.4 x 4.2 in at 80 dpi."""
    assert_png(quick / "fig4_speed.png", png_size((19, 7.5), 120), min_ink=0.05)
    for name in ("fig6_fastest.png", "fig7_slowest.png"):
        assert_png(quick / name, png_size((9.5, 6), 120), min_ink=0.05)
    assert_png(quick / "fig8_mass_ratio.png", png_size((8, 11), 120))
    fig5 = assert_png(quick / "fig5_phase_plane.png")
    # 5 x 4 in at 120 dpi is 600 x 480 px before the crop; its long title may widen it.
    assert 300 < fig5.shape[0] <= 500 and 300 < fig5.shape[1] < 1200
    n_frames, size = gif_frames(quick / "walker_fastest.gif")
    assert n_frames == 13 and size == png_size((6.4, 4.2), 80)
    report = (quick / "report.md").read_text()
    for topic in ("Fig. 4 peak", "Fig. 4 valley", "failures, upper-middle",
                  "failures, bottom-right", "failures, bottom-left", "gait at the best point",
                  "gait in the valley", "period doubling at k = 200", "lighter leg",
                  "Every parameter used", "| `k` | 500 |"):
        assert topic in report, topic
    for name in ("fig4_speed.png", "fig5_phase_plane.png", "fig6_fastest.png", "fig7_slowest.png",
                 "fig8_mass_ratio.png", "walker_fastest.gif"):
        assert f"]({name})" in report


def table(report: str, header: str) -> list[list[str]]:
    """The rows (cells stripped) of the Markdown table under ``header``, without its rule."""
    lines = report.splitlines()
    start = lines.index(header)
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split(" | ")])
    return rows


@pytest.mark.slow
def test_report_tables_hold_one_row_per_claim_and_per_parameter(quick):
    """The claims table has one row per claim the code evaluates, four cells each, with a verdict
    of agrees / partly / differs; the parameter table has one row per model field, in order, with
    the default value every run used (the quick study changes only its swept parameters)."""
    report = (quick / "report.md").read_text()
    claims = table(report, "| topic | the paper | this model | verdict |")
    assert len(claims) >= 9
    assert all(len(row) == 4 for row in claims)
    assert {row[3] for row in claims} <= {"**agrees**", "**partly**", "**differs**"}
    assert len({tuple(row[:2]) for row in claims}) == len(claims)  # no claim twice
    params = table(report, "| parameter | value | meaning |")
    names = [name for model in SECTIONS.values() for name in model.model_fields]
    assert [row[0] for row in params] == [f"`{n}`" for n in names]
    flat = Config().flat()
    for row, name in zip(params, names):
        value = flat[name]
        assert row[1] == (f"{value:.6g}" if isinstance(value, float) else str(value)), name


@pytest.mark.slow
def test_report_numbers_are_the_stores(quick):
    """The report's numbers are its stores': the quick Fig. 4 store is complete on the plan's alpha grid
    and the fastest cell quoted is its best point; the Fig. 8 store holds FIG8_K, m_l = 0.5 / ratio and
    the paper's best shape (alpha 150, kappa 0.8)."""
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


@pytest.mark.slow
def test_a_second_run_resumes_the_stores(quick):
    """Run again on the same store, the Fig. 4 sweep computes no point: all are resumed."""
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
    """On hand-made 3 x 3 grids the verdict follows its rule: agrees for a local extremum in the fastest
    (slowest) quarter, partly for one of the two, differs for neither or for a cell that does not walk."""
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
    """regions cuts the grid in thirds (alpha bottom..upper, kappa left..right, the paper's top view); a
    cell that fell in the bottom-left third agrees with the paper's claim there, and the bottom-right
    claim (stalled) differs when nothing stalls."""
    ds = _grid(np.ones((3, 3)))
    reg = R.regions(ds)
    assert reg["upper-middle"] == (slice(2, 3), slice(1, 2))
    assert reg["bottom-left"] == (slice(0, 1), slice(0, 1))
    fell = S.OUTCOMES.index("fell")
    ds = _grid(np.ones((3, 3)), [[fell, 0, 0], [0, 0, 0], [0, 0, 0]])
    verdicts = {c.topic: c.verdict for c in R.claim_failures(ds)}
    assert verdicts["failures, bottom-left of Fig. 4(b)"] == "agrees"
    assert verdicts["failures, bottom-right of Fig. 4(b)"] == "differs"


def test_a_foot_lifting_off_counts_as_tipping():
    """The issue's reading of "tip forward or backward" includes a stance foot lifting off (the
    outcome lifted_off, with stop_on_lift_off): in the bottom-left third it agrees with the
    paper as a fall does, as in the graded agreement (studies/agreement.py, TIP)."""
    lifted = S.OUTCOMES.index("lifted_off")
    ds = _grid(np.ones((3, 3)), [[lifted, 0, 0], [0, 0, 0], [0, 0, 0]])
    claim = {c.topic: c for c in R.claim_failures(ds)}["failures, bottom-left of Fig. 4(b)"]
    assert claim.verdict == "agrees" and "'fell' or 'lifted_off'" in claim.ours


def test_claims_do_not_depend_on_the_order_of_the_datasets_dimensions():
    """A claim is a fact about the cells, not about how the Dataset orders its dimensions: the
    same grid stored as (kappa, alpha) gives the same claims as (alpha, kappa). The
    non-walking cell sits off the diagonal (alpha = 100, kappa = 60 %), so reading the outcome
    with the axes swapped would name another cell's outcome (a walking one)."""
    collapsed = S.OUTCOMES.index("collapsed")
    ds = _grid([[1, 1, 2], [1, 3, 1], [1, 1, 1]], [[0, 0, collapsed], [0, 0, 0], [0, 0, 0]])
    swapped = ds.transpose("kappa", "alpha")
    for point, fastest in (((100.0, 0.6), True), ((110.0, 0.4), True), ((110.0, 0.4), False)):
        assert R.claim_extremum(swapped, point, fastest) == R.claim_extremum(ds, point, fastest)
    assert "does not walk (collapsed)" in R.claim_extremum(swapped, (100.0, 0.6), True).ours
    assert R.claim_failures(swapped) == R.claim_failures(ds)


def test_a_walking_cell_among_failures_is_no_local_extremum():
    """A walking cell whose every neighbour fails has no speed around it to be a maximum of: the
    claim says so (the rank is still over all walking cells: 2 of them, this one the faster)
    instead of failing on an empty neighbourhood."""
    fell = S.OUTCOMES.index("fell")
    ds = _grid([[2, 1, 1], [1, 1, 1], [1, 1, 0.5]],
               [[0, fell, fell], [fell, fell, fell], [fell, fell, 0]])  # two opposite corners
    claim = R.claim_extremum(ds, (100.0, 0.2), True)
    assert "not a local extremum (none of its neighbours walks)" in claim.ours
    assert "1st fastest of 2 walking cells" in claim.ours
    assert claim.verdict == "partly"  # in the fastest quarter, not a local maximum


@pytest.mark.slow
def test_other_parameters_reach_the_sweeps_and_the_stores_refuse_them(quick):
    """--set reaches the Fig. 4 sweep: resuming the default run's stores with N = 7 is refused by
    the store's fingerprint (exit 2, nothing recomputed), and the report names the default run."""
    res = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(quick), "--force",
                                   "--no-progress", "--set", "N=7"])
    assert res.exit_code == 2
    assert "made by a different sweep" in res.stderr
    assert "`spinewalk reproduce --quick`" in (quick / "report.md").read_text()
    assert R._command(True, {"N": 7, "cable": "tension_only"}) == \
        "spinewalk reproduce --quick --set N=7 --set cable=tension_only"

"""Uneven ground (docs/model.md, "Uneven ground" and "Stochastic stability"): bad terrain input is
refused in one line naming the field; terrain that is the plain slope gives the slope's run to
the bit; the random terrain is the documented draw; every forward touchdown puts the new foot on
the ground; the energy balance closes on rough ground; ``distance_m`` is the hubs' midpoint's
displacement along the mean slope; seed 0's outcomes agree with numbers computed independently;
and ``spinewalk mfpt`` reports the Monte Carlo estimate of the runs it made.

The runs are short (at most 15 s of walking, about 40 front steps): each takes milliseconds once
the kernel is compiled.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.analysis.mfpt import MC_TOLERANCE
from spinewalk.cli import app
from spinewalk.model import terrain as T
from spinewalk.model.params import ParameterError, make_config

EPS = np.finfo(float).eps
RAW_ARRAYS = ("y_final", "data_final", "events", "out_times", "out_y", "out_feet", "out_work",
              "g_min")
RAW_SCALARS = ("outcome", "cause", "t_final", "lift_off_t", "lift_off_wheel", "n_steps", "n_rhs")


def assert_same_run(a, b, skip_guards=()) -> None:
    """Two runs are the same to the bit: every array and number the kernel returned (but the
    smallest values of the guards ``skip_guards``)."""
    for name in RAW_ARRAYS:
        x, y = getattr(a.raw, name), getattr(b.raw, name)
        if name == "g_min":
            x, y = np.delete(x, skip_guards), np.delete(y, skip_guards)
        np.testing.assert_array_equal(x, y, err_msg=name)
    for name in RAW_SCALARS:
        x, y = getattr(a.raw, name), getattr(b.raw, name)
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), name


def write_csv(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def documented_knots(config, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The random terrain's first ``n`` knots as docs/model.md defines them: x_0 = 2 d cos(phi)
    sin(alpha / 2) + terrain_start, x_k = x_0 + k dx, h_0 = 0 and h_k = sigma z_k with
    z = default_rng(seed).standard_normal(n) (written here from the definition, not from
    spinewalk.model.terrain)."""
    w, t = config.walker, config.terrain
    x0 = 2 * config.d * math.cos(w.phi) * math.sin(math.radians(config.spine.alpha) / 2) \
        + t.terrain_start
    z = np.random.default_rng(t.terrain_seed).standard_normal(n)
    h = t.terrain_sigma * z
    h[0] = 0.0
    return x0 + t.terrain_dx * np.arange(n), h


# ---- bad input ----------------------------------------------------------------------------------

BAD_FILES = {  # name -> (file text, words the one-line error must hold)
    "no h column": ("x,z\n0,0\n10,0\n", ["terrain_file", "no column 'h'"]),
    "no x column": ("s,h\n0,0\n10,0\n", ["terrain_file", "no column 'x'"]),
    "no header": ("0,0\n10,0\n", ["terrain_file", "no column"]),
    "empty": ("", ["terrain_file", "empty"]),
    "x decreasing": ("x,h\n0,0\n5,0.01\n4,0\n", ["terrain_file", "line 4", "strictly increasing"]),
    "x repeated": ("x,h\n0,0\n5,0\n5,0.01\n", ["terrain_file", "line 4", "strictly increasing"]),
    "h nan": ("x,h\n0,0\n5,nan\n", ["terrain_file", "line 3", "finite"]),
    "x inf": ("x,h\n0,0\ninf,0\n", ["terrain_file", "line 3", "finite"]),
    "not a number": ("x,h\n0,0\n5,high\n", ["terrain_file", "line 3", "two numbers"]),
    "one value": ("x,h\n0,0\n5\n", ["terrain_file", "line 3", "two numbers"]),
    "one knot": ("x,h\n0,0\n", ["terrain_file", "at least two knots"]),
    # The walker starts on the plain slope (its front foot at x = 2.307 m): h must be 0 up to it,
    # at a knot under it, along a segment reaching under it, or before a first knot beyond it.
    "bump under the start": ("x,h\n0,0\n1,0.02\n2,0\n10,0\n", ["terrain_file", "plain slope",
                                                               "|h| = 0.02"]),
    "segment under the start": ("x,h\n0,0\n2,0\n3,0.05\n", ["terrain_file", "plain slope"]),
    "first knot beyond the start": ("x,h\n5,0.01\n10,0\n", ["terrain_file", "plain slope"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_bad_terrain_file_gets_one_error_naming_it(tmp_path, case):
    """Each kind of bad terrain CSV is refused when the parameters are made (before any run),
    with a ParameterError that names terrain_file, the file and what is wrong with it."""
    text, words = BAD_FILES[case]
    path = write_csv(tmp_path / "ground.csv", text)
    with pytest.raises(ParameterError) as err:
        make_config(terrain_file=str(path))
    message = str(err.value)
    assert str(path) in message and "\n" not in message
    for word in words:
        assert word in message, (word, message)


def test_a_terrain_file_that_cannot_be_read_gets_one_error(tmp_path):
    """A missing file, a directory and bytes that are not text: one error naming terrain_file."""
    (tmp_path / "adir").mkdir()
    (tmp_path / "binary.csv").write_bytes(b"x,h\n\xff\xfe\x00\x81\n")
    for name, word in (("missing.csv", "no such file"), ("adir", "cannot be read"),
                       ("binary.csv", "cannot be read")):
        with pytest.raises(ParameterError, match=f"terrain_file .*{word}"):
            make_config(terrain_file=str(tmp_path / name))


BAD_VALUES = [("terrain_sigma", "-0.01", "greater than or equal to 0"),
              ("terrain_sigma", "nan", "terrain_sigma"),
              ("terrain_dx", "0", "greater than 0"), ("terrain_dx", "-0.1", "greater than 0"),
              ("terrain_seed", "-1", "greater than or equal to 0"),
              ("terrain_seed", "0.5", "terrain_seed"),
              ("terrain_start", "-1", "greater than or equal to 0"),
              ("terrain", "bumpy", "'random' or 'steps'"),
              ("max_steps_front", "-3", "greater than or equal to 0")]


@pytest.mark.parametrize("name, value, words", BAD_VALUES)
def test_bad_terrain_parameters_get_one_error_naming_the_field(name, value, words):
    """Negative sigma, dx <= 0, a negative or fractional seed, an unknown terrain: a
    ParameterError naming the field and what it allows."""
    with pytest.raises(ParameterError) as err:
        make_config(**{name: value})
    assert f"'{name}'" in str(err.value) and words in str(err.value), str(err.value)


@pytest.fixture
def no_run(monkeypatch):
    """``simulate``'s work fails the test: the CLI must refuse bad terrain before running."""
    import importlib

    def forbidden(*args, **kwargs):
        raise AssertionError("the run started before its input was refused")

    monkeypatch.setattr(importlib.import_module("spinewalk.simulate"), "simulate", forbidden)


def refused(args: list[str]) -> str:
    """``spinewalk ARGS`` in-process: exit code 2, one ``error:`` line on stderr, no traceback."""
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert "Traceback" not in result.output and not isinstance(result.exception, AssertionError)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert result.stdout.strip() == ""
    return lines[0]


@pytest.mark.parametrize("case", ["no h column", "x decreasing", "h nan", "bump under the start"])
def test_the_cli_refuses_a_bad_terrain_file_in_one_line(tmp_path, no_run, case):
    """``spinewalk simulate --set terrain_file=BAD`` exits with code 2 and one line naming the
    file, before any run (and nothing is written to --out)."""
    text, words = BAD_FILES[case]
    path = write_csv(tmp_path / "ground.csv", text)
    out = tmp_path / "run.nc"
    line = refused(["simulate", "--set", f"terrain_file={path}", "--out", str(out)])
    assert all(word in line for word in words), line
    assert not out.exists()


@pytest.mark.parametrize("name, value, words", BAD_VALUES[:5])
def test_the_cli_refuses_bad_terrain_parameters_in_one_line(no_run, name, value, words):
    """``spinewalk simulate --set terrain_sigma=-0.01`` (and dx, seed): exit code 2, one line
    naming the field."""
    line = refused(["simulate", "--set", f"{name}={value}"])
    assert f"'{name}'" in line, line


def test_the_mfpt_command_refuses_bad_terrain_in_one_line(tmp_path):
    """``spinewalk mfpt`` checks the terrain before any run (and makes no --store)."""
    store = tmp_path / "s.zarr"
    line = refused(["mfpt", "--runs", "2", "--store", str(store), "--set", "terrain_dx=0"])
    assert "'terrain_dx'" in line
    path = write_csv(tmp_path / "g.csv", BAD_FILES["x decreasing"][0])
    line = refused(["mfpt", "--runs", "2", "--store", str(store), "--set",
                    f"terrain_file={path}"])
    assert "terrain_file" in line and "strictly increasing" in line
    assert not store.exists()


# ---- terrain that is the plain slope -----------------------------------------------------------


@pytest.fixture(scope="module")
def slope_run():
    """5 s of the paper's walker on the plain slope, with its time series (12 front steps)."""
    return sw.simulate(t_end=5.0, output_rate=200)


def test_a_terrain_file_of_zeros_is_the_plain_slope_to_the_bit(tmp_path, slope_run):
    """h = 0 everywhere (knots from before the start to beyond the run's reach) is the plain slope:
    every array of the run equals the slope's run, to the bit."""
    x = np.linspace(-5.0, 60.0, 651)
    path = tmp_path / "zeros.csv"
    np.savetxt(path, np.column_stack([x, np.zeros_like(x)]), delimiter=",", header="x,h",
               comments="")
    run = sw.simulate(t_end=5.0, output_rate=200, terrain_file=str(path))
    assert run.raw.n_steps > 0 and len(run.raw.events) > 20
    assert_same_run(run, slope_run)
    np.testing.assert_array_equal(run.raw.model, slope_run.raw.model)


@pytest.mark.parametrize("params", [
    {"terrain_sigma": 0.0},
    {"terrain_sigma": 0.0, "terrain_seed": 7, "terrain_dx": 0.3, "terrain_start": 2.0},
    {"terrain": "steps", "terrain_sigma": 0.0, "terrain_seed": 3},
], ids=["sigma0", "sigma0-other-settings", "steps-sigma0"])
def test_sigma_zero_is_the_plain_slope_to_the_bit(slope_run, params):
    """terrain_sigma = 0 is the plain slope whatever the other terrain settings: the same run to
    the bit (the slope's own guards, no profile packed)."""
    run = sw.simulate(t_end=5.0, output_rate=200, **params)
    assert_same_run(run, slope_run)
    np.testing.assert_array_equal(run.raw.model, slope_run.raw.model)


# ---- the random terrain --------------------------------------------------------------------------


def test_random_knots_are_the_documented_draw_and_prefix_stable():
    """random_knots is docs/model.md's draw (h_0 = 0, h_k = sigma z_k for k >= 1, x_k = x_0 + k
    dx), and a terrain drawn farther starts with the same knots (prefix-stable), for any seed."""
    config = make_config(terrain_sigma=0.04, terrain_dx=0.07, terrain_seed=11)
    x0 = documented_knots(config, 1)[0][0]
    short = T.random_knots(0.04, 0.07, 11, x0, x0 + 3.0)
    long = T.random_knots(0.04, 0.07, 11, x0, x0 + 300.0)
    n = short[0].size
    assert n >= 3.0 / 0.07 and long[0].size > 100 * n // 2
    for got in (short, long):
        want = documented_knots(config, got[0].size)
        np.testing.assert_array_equal(got[1], want[1])
        np.testing.assert_allclose(got[0], want[0], rtol=0, atol=4 * EPS * got[0][-1])
        assert got[1][0] == 0.0 and np.all(got[1][1:] != 0.0)
    np.testing.assert_array_equal(long[0][:n], short[0])
    np.testing.assert_array_equal(long[1][:n], short[1])
    other = T.random_knots(0.04, 0.07, 12, x0, x0 + 3.0)[1]
    assert not np.array_equal(other, short[1])


def test_the_run_is_packed_with_the_documented_terrain():
    """The ground a rough run was integrated on (its packed model vector) holds docs/model.md's
    knots, reaching past everywhere the run went (a run never reaches the last knot)."""
    run = sw.simulate(terrain_sigma=0.03, t_end=15.0, output_rate=0)
    m = run.raw.model
    assert m[K.P_TERRAIN] == K.TERRAIN_PROFILE
    n = int(m[K.P_N_GROUND])
    x, h = m[K.P_GROUND:K.P_GROUND + n], m[K.P_GROUND + n:K.P_GROUND + 2 * n]
    want_x, want_h = documented_knots(run.config, n)
    np.testing.assert_array_equal(h, want_h)
    np.testing.assert_allclose(x, want_x, rtol=0, atol=4 * EPS * x[-1])
    feet = run.raw.events[:, K.EV_FEET_AFTER_COLS]
    assert feet[:, [0, 2]].max() + run.config.walker.R + run.config.walker.L < x[-1]


@pytest.mark.parametrize("params", [{"terrain_sigma": 0.03},
                                    {"terrain": "steps", "terrain_sigma": 0.01, "terrain_seed": 3}],
                         ids=["random", "steps"])
def test_a_run_that_outruns_its_first_terrain_is_the_same_run(monkeypatch, params):
    """A run is first given terrain for REACH_SPEED x t_end; one that gets farther is run again
    on terrain drawn twice as far (the same up to there). With the first reach 50 times shorter
    (several doublings) the run is the same to the bit: no result depends on the first reach.
    (The smallest distance to the terrain's end, a guard of the run's own terrain, differs.)"""
    full = sw.simulate(t_end=15.0, output_rate=50, **params)
    monkeypatch.setattr(T, "REACH_SPEED", T.REACH_SPEED / 50)
    short = sw.simulate(t_end=15.0, output_rate=50, **params)
    assert short.raw.model.size < full.raw.model.size  # it was drawn less far
    assert full.summary()["distance_m"] > 13.0
    assert_same_run(short, full, skip_guards=[K.G_TERRAIN_END])


# ---- touchdowns on the ground --------------------------------------------------------------------


def touchdown_tolerance(run, feet_x, feet_z, dtheta, dh_dx) -> np.ndarray:
    """How far [m] a new foot may lie off its ground line: the touchdown is located to event_tol
    in time, and the tip's height above the ground changes at most at the tip's speed (it turns
    about the stance foot at the chord 2 R sin(pi / N), |dtheta| chord) times sqrt(1 + G'^2)
    (vertically over ground of slope G'); twice that for the side the locator stops on, plus 32
    ulp of the coordinates for the arithmetic of the foot's position and of G."""
    w = run.config.walker
    chord = 2 * w.R * math.sin(w.alpha0)
    rate = np.abs(dtheta) * chord * np.sqrt(1 + (math.tan(w.phi) + np.abs(dh_dx)) ** 2)
    return 2 * run.config.run.event_tol * rate + 32 * EPS * (np.abs(feet_x) + np.abs(feet_z) + 1)


def forward_touchdowns(run):
    """(wheel, new foot x, z, the wheel's dtheta before) of every forward touchdown, read from
    the events table."""
    ev = run.events
    fwd = ev["direction"].values == 1
    wheel = ev["wheel"].values[fwd]
    after = ev["state_after"].sel(event=ev["event"][fwd])
    before = ev["state_before"].sel(event=ev["event"][fwd])
    x = np.where(wheel == "rear", after.sel(coordinate="x_r"), after.sel(coordinate="x_f"))
    z = np.where(wheel == "rear", after.sel(coordinate="z_r"), after.sel(coordinate="z_f"))
    dth = np.where(wheel == "rear", before.sel(coordinate="dtheta_r"),
                   before.sel(coordinate="dtheta_f"))
    return wheel, x, z, dth


@pytest.mark.numerics
@pytest.mark.parametrize("sigma, seed", [(0.03, 0), (0.02, 5), (0.06, 0)])
def test_every_forward_touchdown_puts_the_foot_on_the_random_ground(sigma, seed):
    """The new foot is the next leg's tip where it reaches the ground: z = G(x) = -x tan(phi) +
    h(x), with h docs/model.md's knots through numpy.interp, to the touchdown tolerance (a few
    1e-12 m; the feet land on bumps of sigma, so the test is not met by the slope line)."""
    run = sw.simulate(terrain_sigma=sigma, terrain_seed=seed, t_end=15.0, output_rate=0)
    wheel, x, z, dth = forward_touchdowns(run)
    assert len(x) >= 20
    kx, kh = documented_knots(run.config, 2000)
    phi = run.config.walker.phi
    h = np.interp(x, kx, kh)
    dh = np.interp(x, kx[:-1], np.diff(kh) / np.diff(kx))  # the gradient near the foot, bounded
    dh = np.maximum(np.abs(dh), np.max(np.abs(np.diff(kh) / np.diff(kx))))
    gap = z - (-x * math.tan(phi) + h)
    tol = touchdown_tolerance(run, x, z, dth, dh)
    assert np.all(np.abs(gap) <= tol), np.max(np.abs(gap) / tol)
    assert np.max(tol) < 1e-10
    assert np.median(np.abs(h)) > sigma / 10  # on the bumps, not the slope line
    assert set(wheel) == {"rear", "front"}


@pytest.mark.numerics
def test_every_forward_touchdown_on_the_step_terrain_meets_the_line_it_drew():
    """Step terrain: wheel i's k-th forward touchdown meets z = -x tan(phi) + sigma zeta_{i,k},
    zeta_{i,k} the k-th draw of numpy.random.default_rng([seed, i]).standard_normal() one at a
    time (rear 0, front 1), to the touchdown tolerance; a run with no backward step (which would
    put a foot back on its previous line) so that the k-th forward touchdown is the k-th draw."""
    seed, sigma = 3, 0.01
    run = sw.simulate(terrain="steps", terrain_sigma=sigma, terrain_seed=seed, t_end=15.0,
                      output_rate=0)
    assert run.outcome is sw.Outcome.WALKING
    assert np.all(run.events["direction"].values == 1)
    wheel, x, z, dth = forward_touchdowns(run)
    phi = run.config.walker.phi
    for i, name in enumerate(("rear", "front")):
        rng = np.random.default_rng([seed, i])
        mine = wheel == name
        zeta = np.array([rng.standard_normal() for _ in range(int(mine.sum()))])
        gap = z[mine] - (-x[mine] * math.tan(phi) + sigma * zeta)
        tol = touchdown_tolerance(run, x[mine], z[mine], dth[mine], 0.0)
        assert mine.sum() >= 30 and np.all(np.abs(gap) <= tol), (name, np.max(np.abs(gap) / tol))
        # and not the line of a neighbouring draw: the offsets differ by far more than tol
        assert np.all(np.abs(np.diff(sigma * zeta)) > 1e3 * tol.max())


# ---- energy and distance -------------------------------------------------------------------------


@pytest.mark.numerics
@pytest.mark.parametrize("params", [
    {"terrain_sigma": 0.03},
    {"terrain_sigma": 0.06},  # stalls at 7.03 s
    {"terrain_sigma": 0.1},  # falls at 4.80 s
    {"terrain_sigma": 0.02, "terrain_seed": 9, "terrain_dx": 0.05},
    {"terrain": "steps", "terrain_sigma": 0.02, "terrain_seed": 1},
], ids=["sigma0.03", "stall", "fall", "fine-knots", "steps"])
def test_the_energy_balance_closes_on_rough_ground(params):
    """E(t) - E(0) + impact losses + damping losses = 0 on rough ground to 1e-8 of E(0), the
    tolerance tests/test_energy.py holds the slope's default run to, at the end and at every
    sample (gravity on rough ground uses the real heights; the impacts lose energy as on the
    slope)."""
    run = sw.simulate(t_end=15.0, output_rate=200, **params)
    s = run.summary()
    assert s["n_steps_front"] >= 10 and s["impact_loss_J"] > 0.1
    assert abs(s["energy_residual_rel"]) < 1e-8
    ts = run.timeseries
    e = ts["total_energy"].values
    residual = e - e[0] + ts["impact_loss"].values + ts["damping_loss"].values
    assert np.max(np.abs(residual)) / abs(e[0]) < 1e-8


@pytest.mark.parametrize("params", [{"terrain_sigma": 0.03}, {"terrain_sigma": 0.01,
                                                              "terrain_seed": 4}, {}])
def test_distance_is_the_hubs_midpoint_displacement_along_the_mean_slope(params):
    """distance_m = (midpoint(t_end) - midpoint(0)) . (cos phi, -sin phi), the midpoint of the
    hubs read from the time series (computed by the kernel's observables from the angles and
    feet), to 1e-12 m (rounding of coordinates of ~10 m)."""
    run = sw.simulate(t_end=15.0, output_rate=20, **params)
    assert run.outcome is sw.Outcome.WALKING
    ts = run.timeseries
    assert ts["time"].values[-1] == run.t_final == 15.0
    hx, hz = ts["hub_x"].values.mean(axis=1), ts["hub_z"].values.mean(axis=1)
    phi = run.config.walker.phi
    along = (hx[-1] - hx[0]) * math.cos(phi) - (hz[-1] - hz[0]) * math.sin(phi)
    d = run.summary()["distance_m"]
    assert d == pytest.approx(along, abs=1e-12) and d > 10.0


# ---- independent numbers -------------------------------------------------------------------------

# Outcomes of the paper's default walker on seed 0 (terrain_dx = 0.1, t_end = 15 s), computed by an
# independent implementation of docs/model.md's uneven ground; times of a stall or a fall to
# 1e-3 s (the located event is exact to event_tol; the two codes' integrators differ by far less
# than a millisecond in when the state crosses the guard), speeds of walks to 1e-3 m/s.
INDEPENDENT = [
    ({"terrain_sigma": 0.01}, "walking", None, 0.928),
    ({"terrain_sigma": 0.03}, "walking", None, 0.959),
    ({"terrain_sigma": 0.06}, "stalled", 7.031, None),
    ({"terrain_sigma": 0.1}, "fell", 4.796, None),
    ({"terrain_sigma": 0.03, "N": 12, "phi": 0.05}, "stalled", 8.629, None),
]


@pytest.mark.numerics
@pytest.mark.parametrize("params, outcome, t_fail, speed", INDEPENDENT,
                         ids=["s0.01", "s0.03", "s0.06", "s0.1", "N12"])
def test_seed_zero_outcomes_agree_with_an_independent_implementation(params, outcome, t_fail,
                                                                     speed):
    """The reported outcome, and the time of a stall or fall (or a walk's speed), agree with the
    independent numbers to 1e-3 s (1e-3 m/s)."""
    run = sw.simulate(terrain_dx=0.1, terrain_seed=0, t_end=15.0, output_rate=0, **params)
    s = run.summary()
    assert s["outcome"] == outcome, (s["outcome"], s["cause"])
    if t_fail is not None:
        assert abs(s["t_end_s"] - t_fail) <= 1e-3, s["t_end_s"]
        assert s["speed_mps"] is None
    else:
        assert abs(s["speed_mps"] - speed) <= 1e-3, s["speed_mps"]


# ---- spinewalk mfpt --------------------------------------------------------------------------------

MFPT_KEYS = {"method", "mfpt_steps", "mfpt_lower", "ci95", "runs", "max_steps", "steps",
             "failures", "modes", "causes", "histogram", "kernel_s", "rtol", "atol"}


def test_spinewalk_mfpt_is_the_function():
    """``spinewalk.mfpt(...)`` in Python is the command's function (not a module of that name),
    loaded on first use; it returns what ``spinewalk mfpt --json`` prints (as a dict)."""
    from spinewalk.analysis import mfpt as module

    assert sw.mfpt is module.mfpt and "mfpt" in dir(sw)
    out = sw.mfpt({"terrain_sigma": 0.1}, runs=2, max_steps=5, workers=1).to_dict()
    assert MFPT_KEYS <= set(out) and out["runs"] == 2


def test_the_mfpt_command_counts_the_steps_of_its_runs():
    """``spinewalk mfpt --json --runs 6 --max-steps 30 --seed 4 --set terrain_sigma=0.05``: the
    JSON holds the documented keys; S is the sum of n_steps_front of the six runs simulated one
    by one (terrain_seed = 4 .. 9, at most 30 front steps), F the runs that did not walk, the
    estimate S / F with its interval, and the modes count the failures' outcomes. The runs
    integrate at the Monte Carlo tolerance the JSON reports (rtol = atol = MC_TOLERANCE)."""
    args = ["mfpt", "--json", "--runs", "6", "--max-steps", "30", "--seed", "4", "--workers",
            "1", "--set", "terrain_sigma=0.05"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, (result.output, result.exception)
    out = json.loads(result.stdout)
    assert MFPT_KEYS <= set(out), MFPT_KEYS - set(out)
    assert out["rtol"] == out["atol"] == MC_TOLERANCE
    runs = [sw.simulate(terrain_sigma=0.05, terrain_seed=4 + i, max_steps_front=30, t_end=500.0,
                        output_rate=0, rtol=MC_TOLERANCE, atol=MC_TOLERANCE).summary()
            for i in range(6)]
    steps = sum(r["n_steps_front"] for r in runs)
    failed = [r for r in runs if r["outcome"] != "walking"]
    assert all(r["n_steps_front"] == 30 for r in runs if r["outcome"] == "walking")
    assert 1 <= len(failed) <= 5, [r["outcome"] for r in runs]  # both kinds: the count is tested
    assert out["steps"] == steps and out["failures"] == len(failed)
    assert out["runs"] == 6 and out["max_steps"] == 30 and out["method"] == "mc"
    assert out["mfpt_steps"] == pytest.approx(steps / len(failed), rel=1e-12)
    assert out["mfpt_lower"] is None
    assert out["ci95"][0] < out["mfpt_steps"] < out["ci95"][1]
    modes: dict[str, int] = {}
    for r in failed:
        modes[r["outcome"]] = modes.get(r["outcome"], 0) + 1
    assert out["modes"] == modes
    assert sum(out["histogram"]["counts"]) == len(failed)
    assert 0 < out["kernel_s"] < 60
    # The table a reader sees states the same numbers as the JSON: the estimate and its
    # interval to 4 digits, the counts, each failure mode and cause.
    table = CliRunner().invoke(app, [a for a in args if a != "--json"] + ["--no-progress"],
                               env={"COLUMNS": "200"})
    assert table.exit_code == 0, table.output
    low, high = out["ci95"]
    assert (f"{out['mfpt_steps']:.4g} front steps (95 %: {low:.4g} .. {high:.4g})"
            in table.stdout)
    assert f"6 of at most 30 front steps, {steps} steps in all" in table.stdout
    assert f"{len(failed)}: " in table.stdout
    for name, n in [*modes.items(), *out["causes"].items()]:
        assert f"{name} {n}" in table.stdout or f"{name}: {n}" in table.stdout


def test_the_mfpt_command_reports_its_memory_check_as_its_runs_give_it():
    """On ground where 12 runs of at most 15 steps mostly fail (sigma = 0.1), the JSON's memory
    check is ``hazard_change`` of the runs simulated one by one, the table shows it in a row,
    and the warning line is on stderr exactly where the check says not memoryless."""
    from spinewalk.analysis.mfpt_stats import hazard_change

    args = ["mfpt", "--runs", "12", "--max-steps", "15", "--workers", "1", "--set",
            "terrain_sigma=0.1"]
    result = CliRunner().invoke(app, args + ["--json"])
    assert result.exit_code == 0, (result.output, result.exception)
    out = json.loads(result.stdout)
    runs = [sw.simulate(terrain_sigma=0.1, terrain_seed=i, max_steps_front=15, t_end=500.0,
                        output_rate=0, rtol=MC_TOLERANCE, atol=MC_TOLERANCE).summary()
            for i in range(12)]
    want = hazard_change([r["n_steps_front"] for r in runs],
                         [r["outcome"] != "walking" for r in runs])
    assert want["memoryless"] is not None  # 10 failures or more: a verdict
    for key, value in want.items():
        assert out[key] == (pytest.approx(value, rel=1e-12) if key == "hazard_ratio" else value)
    assert ("not memoryless" in result.stderr) == (want["memoryless"] is False)
    table = CliRunner().invoke(app, args + ["--no-progress"], env={"COLUMNS": "200"})
    assert table.exit_code == 0, table.output
    assert f"after step {want['hazard_split_step']} over before it" in table.stdout


def test_a_monte_carlo_run_may_outlast_a_plain_runs_limit():
    """``--max-steps 50000`` gives each run a t_end of (50000 + 2) x 5 s + 1 = 250011 s, past the
    1e5 s a plain run may last: a run capped in front steps may last 1e7 s (its terrain is drawn
    for its steps), so the command runs (sigma = 0.1, where the walker falls within seconds: one
    cheap run). Past 1e7 s the cap is refused in one error; so is a plain run past 1e5 s, naming
    max_steps_front."""
    from spinewalk.analysis.mfpt import run_params

    assert run_params(make_config(terrain_sigma=0.1), 50_000)["t_end"] == 250_011.0
    result = CliRunner().invoke(app, ["mfpt", "--json", "--runs", "1", "--max-steps", "50000",
                                      "--workers", "1", "--set", "terrain_sigma=0.1"])
    assert result.exit_code == 0, (result.output, result.exception)
    out = json.loads(result.stdout)
    assert out["failures"] == 1 and out["max_steps"] == 50_000 and out["steps"] < 50
    with pytest.raises(sw.ParameterError, match="lower max_steps"):
        run_params(make_config(terrain_sigma=0.1), 2_000_000)
    with pytest.raises(sw.ParameterError, match="max_steps_front > 0"):
        sw.Run(t_end=2e5)
    assert sw.Run(t_end=2e5, max_steps_front=1).t_end == 2e5


def test_the_monte_carlo_tolerance_leaves_the_statistics_unchanged():
    """Monte Carlo integrates at rtol = atol = MC_TOLERANCE (1e-6), not the default 1e-10. What
    it estimates does not change: on the same 60 terrains (sigma = 0.05, where every run fails,
    MFPT ~ 50), the runs' outcomes and step counts agree run by run except where a walker stalls
    at the edge of standing still (about 1 % of runs at this sigma: 2 of 300 measured), so at
    most 3 of 60 may differ (for a 1 % rate, more than 3 has probability 0.3 %); the others'
    times of failure agree to 1 ms (a stall's time is its clock's, not an event's); and the MFPT
    moves by less than a tenth of its 95 % interval's relative half-width (about 25 % for 60
    failures). A tolerance the runs set themselves (--set rtol=...) is the one used."""
    from spinewalk.analysis.mfpt import run_params
    from spinewalk.analysis.mfpt_stats import mfpt_estimate

    def runs(**tol):
        base = run_params(make_config(terrain_sigma=0.05, **tol), 200)
        assert (base["rtol"], base["atol"]) == ((1e-10,) * 2 if tol else (MC_TOLERANCE,) * 2)
        out = [sw.simulate(**base, terrain_seed=i).summary() for i in range(60)]
        return [(r["outcome"], r["n_steps_front"]) for r in out], [r["t_end_s"] for r in out]

    (fast, t_fast), (exact, t_exact) = runs(), runs(rtol=1e-10, atol=1e-10)
    same = [i for i, (x, y) in enumerate(zip(fast, exact)) if x == y and x[0] != "stalled"]
    assert max(abs(t_fast[i] - t_exact[i]) for i in same) < 1e-3  # failure times to 1 ms
    differ = sum(1 for x, y in zip(fast, exact) if x != y)
    assert differ <= 3, [(i, x, y) for i, (x, y) in enumerate(zip(fast, exact)) if x != y]
    a, b = (mfpt_estimate(sum(n for _, n in r), sum(o != "walking" for o, _ in r))
            for r in (fast, exact))
    assert b.failures >= 50
    half_width = (b.ci95[1] - b.ci95[0]) / 2 / b.mfpt_steps
    assert abs(a.mfpt_steps - b.mfpt_steps) / b.mfpt_steps < 0.1 * half_width


def test_the_mfpt_command_draws_progress_on_stderr_only():
    """With a terminal (forced), the progress bar goes to stderr; stdout holds the result
    only: the table, or with --json one JSON document (no progress with --json)."""
    args = ["mfpt", "--runs", "3", "--max-steps", "5", "--workers", "1", "--set",
            "terrain_sigma=0.05"]
    env = {"TTY_COMPATIBLE": "1", "COLUMNS": "120"}
    table = CliRunner().invoke(app, args, env=env)
    assert table.exit_code == 0, table.output
    assert "sweep" in table.stderr and "3/3" in table.stderr  # the bar, finished
    assert "sweep" not in table.stdout and "3/3" not in table.stdout
    assert "MFPT" in table.stdout and "mean first-passage time" in table.stdout
    plain = CliRunner().invoke(app, [*args, "--json"], env=env)
    assert plain.exit_code == 0, plain.output
    assert set(json.loads(plain.stdout)) >= MFPT_KEYS  # stdout is the JSON document alone
    assert "3/3" not in plain.stderr


# ---- the gait analysis and rough ground --------------------------------------------------------


@pytest.mark.parametrize("args", [["--set", "terrain_sigma=0.02"],
                                  ["--set", "terrain=steps", "--set", "terrain_sigma=0.02"]])
def test_the_gait_analysis_refuses_rough_ground_in_one_line(args):
    """A limit cycle is a property of the plain slope: on rough ground each step depends on
    where the feet land, so there is none to find. ``spinewalk gait`` (and every analysis built
    on the return map) refuses such a walker before any work, in one line naming its terrain,
    instead of reporting that the map left the cycle's family."""
    line = refused(["gait", *args])
    assert "plain slope" in line and "terrain_sigma = 0.02" in line and "terrain_sigma = 0" in line
    from spinewalk.analysis.cycles import limit_cycle

    with pytest.raises(ParameterError, match="rough ground"):
        limit_cycle(make_config(terrain_sigma=0.02))


def test_the_gait_objectives_of_a_rough_design_are_its_plain_slopes():
    """A search on rough ground that also asks for the spectral radius gets the design's
    plain-slope cycle's (as for gsn): the same number as the plain design's, to the bit. And
    ``on_plain_slope`` leaves a plain configuration alone and changes nothing but the ground."""
    from spinewalk.search.objectives import _spectral_radius

    plain = make_config()
    rough = make_config(terrain_sigma=0.03, terrain_seed=4)
    assert plain.on_plain_slope() is plain
    assert rough.on_plain_slope().flat() == {**rough.flat(), "terrain_sigma": 0.0}
    assert _spectral_radius(rough) == _spectral_radius(plain) < 1


@pytest.mark.parametrize("args, named", [
    (["mfpt", "--set", "terrain_sigma=0.03", "--set", "terrain_seed=4"], ["terrain_seed"]),
    (["mfpt", "--set", "terrain_sigma=0.03", "--set", "max_steps_front=9"], ["max_steps_front"]),
    (["robustness", "--set", "terrain_sigma=0.03", "--set", "terrain_seed=2"],
     ["terrain_sigma", "terrain_seed"]),
])
def test_the_rough_ground_commands_refuse_what_they_set_per_run(args, named, tmp_path):
    """``spinewalk mfpt`` walks run i on terrain_seed = --seed + i with --max-steps; the study
    sets its own sigmas and seeds: a --set of one of those would change nothing, so it is
    refused before any work, in one line naming each."""
    if args[0] == "robustness":
        args = [*args, "--out", str(tmp_path / "study")]
    line = refused(args)
    assert all(f"{name} (" in line for name in named), line
    assert not (tmp_path / "study").exists()
    if args[0] == "mfpt":  # the Python API the same way
        with pytest.raises(ParameterError, match=f"mfpt sets {named[0]}"):
            sw.mfpt({"terrain_sigma": 0.03}, **{named[0]: 4})

"""Every picture of a run draws the ground the run walked on (docs/model.md, "Uneven ground"):
the polylines of ``plots.ground`` are the spec's ground (the random terrain's knots, a file's knots,
the plain slope, the step terrain's lines at the kernel's offsets), and the animation, the
``simulate --plot`` figure and the explorer's walker view draw exactly those polylines."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from typer.testing import CliRunner

import spinewalk as sw
from helpers import assert_png, gif_frames
from spinewalk import _kernel as K
from spinewalk.cli import app
from spinewalk.plots import animation as A
from spinewalk.plots import ground as G
from spinewalk.plots.trajectory import trajectory_figure

T_END = 2.0  # [s]: a couple of steps of each wheel, on the terrain past terrain_start
SIGMA = 0.02  # [m]
KNOT_TOL = 1e-12  # [m]: numpy.interp at a knot returns its h (up to the slope's x tan(phi) rounding)
FOOT_TOL = 1e-9  # [m]: a new foot is the leg tip at the located touchdown, on its line to round-off
# Knots of a terrain file: h = 0 up to past the front foot's start (x = 2.32 m), then bumps.
FILE_KNOTS = ((0.0, 0.0), (2.9, 0.0), (3.1, 0.02), (3.4, -0.01), (3.8, 0.015), (50.0, 0.0))


@pytest.fixture(scope="module")
def flat():
    return sw.simulate(t_end=T_END)


@pytest.fixture(scope="module")
def rough():
    return sw.simulate(t_end=T_END, terrain_sigma=SIGMA, terrain_dx=0.2, terrain_seed=3)


@pytest.fixture(scope="module")
def steps():
    return sw.simulate(t_end=T_END, terrain="steps", terrain_sigma=SIGMA, terrain_seed=2)


@pytest.fixture(scope="module")
def profile_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("terrain") / "bumps.csv"
    path.write_text("x,h\n" + "".join(f"{x!r},{h!r}\n" for x, h in FILE_KNOTS))
    return path


@pytest.fixture(scope="module")
def from_file(profile_file):
    return sw.simulate(t_end=T_END, terrain_file=str(profile_file))


def spec_knots(traj):
    """The random terrain's knots by docs/model.md: x_k = x_0 + k dx from the front foot's start
    plus terrain_start, h = sigma * default_rng(seed).standard_normal(n) with h_0 = 0 (n: as many
    as the run's model vector holds; the draws are prefix-stable)."""
    c = traj.config
    t = c.terrain
    x0 = 2 * c.d * math.cos(c.walker.phi) * math.sin(math.radians(c.spine.alpha) / 2) + t.terrain_start
    n = int(G.run_model(traj)[K.P_N_GROUND])
    h = t.terrain_sigma * np.random.default_rng(t.terrain_seed).standard_normal(n)
    h[0] = 0.0
    return x0 + t.terrain_dx * np.arange(n), h


def test_a_profile_is_drawn_through_its_knots(rough, from_file):
    """The random terrain's and a file's ground polyline runs from x_lo to x_hi through every knot
    in between and nothing else, at z = -x tan(phi) + h_k (to KNOT_TOL), and at the ends on the
    constant continuation of h (0 before the first knot)."""
    file_x, file_h = np.array(FILE_KNOTS).T
    for traj, (kx, kh) in ((rough, spec_knots(rough)), (from_file, (file_x, file_h))):
        tan_phi = math.tan(traj.config.walker.phi)
        x_lo, x_hi = -1.0, float(kx[4]) + 0.05  # the first knots and a bit of a segment
        (line,) = G.ground_lines(traj, x_lo, x_hi)
        assert line.wheel is None
        inside = (kx > x_lo) & (kx < x_hi)
        np.testing.assert_array_equal(line.x, np.concatenate([[x_lo], kx[inside], [x_hi]]))
        np.testing.assert_allclose(line.z[1:-1], -kx[inside] * tan_phi + kh[inside],
                                   rtol=0, atol=KNOT_TOL)
        assert abs(line.z[0] - (-x_lo * tan_phi + kh[0])) <= KNOT_TOL
        h_end = kh[4] + (kh[5] - kh[4]) * (x_hi - kx[4]) / (kx[5] - kx[4])
        assert abs(line.z[-1] - (-x_hi * tan_phi + h_end)) <= KNOT_TOL
        assert np.any(kh[inside] != 0.0)  # the range does hold bumps


def test_the_plain_slope_is_its_straight_line(flat):
    """On the plain slope (and on every ground that is the plain slope: sigma = 0 random or step
    terrain) the ground is one straight line z = -x tan(phi), its two ends only."""
    tan_phi = math.tan(flat.config.walker.phi)
    (line,) = G.ground_lines(flat, -3.0, 7.0)
    np.testing.assert_array_equal(line.x, [-3.0, 7.0])
    np.testing.assert_array_equal(line.z, -line.x * tan_phi)
    assert G.is_flat(flat) and G.footholds(flat) == []
    zero_steps = sw.simulate(t_end=0.2, terrain="steps", terrain_sigma=0.0)
    assert G.is_flat(zero_steps)


def _check_footholds(traj):
    """Every touchdown's new foot (the events table) has a foothold of its wheel whose segment
    holds it: within its x range and on its line to FOOT_TOL; the last offsets are the run
    state's at the end (D_OFFSET)."""
    tan_phi = math.tan(traj.config.walker.phi)
    holds = G.footholds(traj)
    ev = traj.raw.events
    assert len(holds) == 2 + len(ev)
    lines = G.ground_lines(traj, -10.0, 100.0)
    assert len(lines) == len(holds)
    for row, hold, line in zip(ev, holds[2:], lines[2:]):
        wheel = int(row[K.EV_WHEEL])
        x, z = row[K.EV_FEET_AFTER + 2 * wheel:K.EV_FEET_AFTER + 2 * wheel + 2]
        assert hold.wheel == line.wheel == wheel and hold.t == row[K.EV_T]
        assert line.x[0] < x < line.x[1]
        assert abs(line.x[1] - line.x[0] - traj.config.walker.step_length) < 1e-12
        z_line = np.interp(x, line.x, line.z)
        assert abs(z - z_line) <= FOOT_TOL, (row[K.EV_T], z - z_line)
        assert abs(z - (-x * tan_phi + hold.offset)) <= FOOT_TOL
    for wheel in (K.REAR, K.FRONT):
        last = [h for h in holds if h.wheel == wheel][-1]
        assert last.offset == traj.raw.data_final[K.D_OFFSET[wheel]]
    return holds


def test_step_segments_sit_at_the_offsets_the_run_met(steps):
    """The step terrain: each forward touchdown's foot lies on its segment (its wheel's line at
    the offset replayed from the model's draws), the k-th forward touchdown of wheel i meets
    sigma zeta_{i,k}, the draws of default_rng([seed, i]) one at a time (a run without backward
    touchdowns), and both wheels start on the plain slope (offset 0)."""
    holds = _check_footholds(steps)
    assert [h.offset for h in holds[:2]] == [0.0, 0.0]
    assert all(h.direction == K.FORWARD for h in holds[2:])
    for wheel in (K.REAR, K.FRONT):
        rng = np.random.default_rng([steps.config.terrain.terrain_seed, wheel])
        met = [h.offset for h in holds[2:] if h.wheel == wheel]
        assert len(met) >= 2
        assert met == [SIGMA * rng.standard_normal() for _ in met]


def test_a_backward_touchdown_goes_back_to_the_previous_foots_line():
    """A backward touchdown puts the foot back on the line of the wheel's previous foot (the plain
    slope before its first forward step): its foot lies on that segment, at that offset."""
    traj = sw.simulate(t_end=3.0, terrain="steps", terrain_sigma=0.1, terrain_seed=1,
                       output_rate=0)
    holds = _check_footholds(traj)
    back = [j for j, h in enumerate(holds) if h.direction == K.BACKWARD]
    assert back, "this run (found by trying seeds) rolls back once"
    for j in back:
        mine = [h for h in holds[:j] if h.wheel == holds[j].wheel]
        before_last = mine[-2].offset if len(mine) >= 2 else 0.0
        assert holds[j].offset == before_last


def test_the_animation_draws_the_ground_polyline(rough, steps, flat, tmp_path):
    """The animation's ground artist holds ground_lines over the run's extent: a terrain profile as
    one line, the step terrain as segments in the wheels' colours; the plain slope is the line
    from -1 km to 1 km it always was. A GIF on random terrain is written, its frames moving."""
    path = A.animate(rough, tmp_path / "rough.gif", seconds=0.5, fps=10, dpi=40)
    n, _ = gif_frames(path)
    assert n == 6
    margin = 2.0 + rough.config.walker.R  # draw_walker's half_width plus a leg
    for traj in (rough, steps, flat):
        fig, ax = plt.subplots()
        artists = A.draw_walker(ax, traj, 0)
        (artist,) = artists["ground"]
        if traj is flat:
            x = np.array([-1e3, 1e3])
            np.testing.assert_array_equal(artist.get_xydata(),
                                          np.column_stack([x, -x * math.tan(flat.config.walker.phi)]))
            assert artist.get_color() == "0.35" and artist.get_linewidth() == 1.5
        elif traj is rough:
            (line,) = G.ground_lines(rough, *G.run_extent(rough, margin))
            np.testing.assert_array_equal(artist.get_xydata(), np.column_stack([line.x, line.z]))
        else:
            lines = G.ground_lines(steps, *G.run_extent(steps, margin))
            assert isinstance(artist, LineCollection)
            segments = artist.get_segments()
            assert len(segments) == len(lines) >= 6
            for seg, line in zip(segments, lines):
                np.testing.assert_array_equal(seg, np.column_stack([line.x, line.z]))
            colors = [tuple(c) for c in artist.get_colors()]
            assert colors == [to_rgba(G.WHEEL_COLORS[line.wheel]) for line in lines]
        plt.close(fig)


def test_the_plot_figure_shows_the_walker_on_its_ground(rough, flat, tmp_path):
    """simulate --plot on uneven ground adds the walker snapshot on the run's ground (the same
    polyline) below the paper's panels; on the plain slope the figure is the paper's 13 x 7 in
    with its five axes, as before. The command writes the figure for the step terrain."""
    fig = trajectory_figure(rough)
    snapshot = [ax for ax in fig.axes if ax.get_title().startswith("the walker at")]
    assert len(snapshot) == 1
    (line,) = G.ground_lines(rough, *G.run_extent(rough, 2.0 + rough.config.walker.R))
    drawn = [ln.get_xydata() for ln in snapshot[0].get_lines()]
    assert any(d.shape == (line.x.size, 2) and np.array_equal(d, np.column_stack([line.x, line.z]))
               for d in drawn)
    plt.close(fig)
    fig = trajectory_figure(flat)
    assert len(fig.axes) == 5 and tuple(fig.get_size_inches()) == (13, 7)
    plt.close(fig)
    png = tmp_path / "steps.png"
    result = CliRunner().invoke(app, ["simulate", "--t-end", "2", "--set", "terrain=steps",
                                      "--set", f"terrain_sigma={SIGMA}", "--plot", str(png)])
    assert result.exit_code == 0, result.output
    assert_png(png, (13 * 130, 10 * 130))


def test_the_explorer_walker_view_draws_the_same_ground(rough, steps, flat):
    """The explorer's walker view sends the run's ground once per run: a profile's polyline as
    sw-ground, the step terrain's segments (wheel colours) as sw-ground-steps, the plain slope as
    its straight line with no segments."""
    from spinewalk.explore.walker import VIEW_WIDTH_M, WalkerView

    view = WalkerView()
    for traj in (rough, steps, flat):
        view.show_run(traj)
        margin = VIEW_WIDTH_M / 2 + traj.config.walker.R
        lines = G.ground_lines(traj, *G.run_extent(traj, margin))
        if traj is flat:
            x = np.array([-1e3, 1e3])
            np.testing.assert_array_equal(view.ground.data["y"], -x * math.tan(flat.config.walker.phi))
            assert view.steps.data["xs"] == []
        elif traj is rough:
            np.testing.assert_array_equal(view.ground.data["x"], lines[0].x)
            np.testing.assert_array_equal(view.ground.data["y"], lines[0].z)
            assert view.steps.data["xs"] == []
        else:
            assert len(view.ground.data["x"]) == 0
            assert len(view.steps.data["xs"]) == len(lines)
            for xs, ys, line in zip(view.steps.data["xs"], view.steps.data["ys"], lines):
                np.testing.assert_array_equal(xs, line.x)
                np.testing.assert_array_equal(ys, line.z)
            assert view.steps.data["color"] == [G.WHEEL_COLORS[line.wheel] for line in lines]
        view.show_frame(0)


def test_the_form_takes_the_terrain_parameters(tmp_path, profile_file):
    """The explorer's form has a field for every terrain parameter, in the terrain card; typed
    values give the Config make_config gives; a terrain_file outside the explorer's root is
    refused next to its field (the file is not read), one under it is used by its real path."""
    from spinewalk.explore.form import DesignForm
    from spinewalk.explore.security import Root
    from spinewalk.model.params import Terrain, make_config

    form = DesignForm(lambda: None, Root(tmp_path))
    assert set(Terrain.model_fields) <= set(form.fields)
    card = [c for c in form.panel() if "sw-section-terrain" in (c.css_classes or [])]
    assert len(card) == 1 and len(card[0].objects) == len(Terrain.model_fields)
    form.fields["terrain"].input.value = "steps"
    form.fields["terrain_sigma"].input.value = "0.03"
    form.fields["terrain_seed"].input.value = "7"
    config = form.config()
    assert config == make_config(terrain="steps", terrain_sigma=0.03, terrain_seed=7)
    form.fields["terrain"].input.value = "random"
    form.fields["terrain_file"].input.value = str(profile_file)  # not under tmp_path
    assert form.config() is None
    message = form.fields["terrain_file"].message.object
    assert "sw-error" in message and "outside the explorer's root" in message
    inside = tmp_path / "ground.csv"
    inside.write_text(profile_file.read_text())
    form.fields["terrain_file"].input.value = "ground.csv"  # (relative: to the root)
    config = form.config()
    assert config is not None and config.terrain.terrain_file == str(inside.resolve())

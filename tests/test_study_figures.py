"""The study figures (Fig. 4, the sweep map, Fig. 8) and the animation draw the data given,
and never draw a point that does not walk at a value it does not have."""

import itertools

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import rgb_to_hsv, to_rgb
from PIL import Image

import spinewalk as sw
from spinewalk.model.geometry import cable_endpoints, hubs, rod_point
from spinewalk.model.params import ParameterError
from spinewalk.plots import animation, study
from spinewalk.studies import sweep as S


@pytest.fixture(scope="module")
def shape_ds():
    # 175 deg collapses (two different causes at kappa 0.2 and 0.6), the others walk.
    return S.run_sweep({"alpha": [140.0, 150.0, 175.0], "kappa": [0.2, 0.6, 0.8]},
                       {"t_end": 6.0}, workers=1)


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_speed_map_draws_walking_speeds_and_blanks_the_rest(shape_ds):
    """Walking cells carry their speed, the others are masked; marks are where asked, with a
    contrasting outline (white on the white legend would vanish), the legend off the cells."""
    fig = study.speed_map(shape_ds, marks=[("p", 0.6, 150.0, "ws")])
    ax = fig.axes[0]
    drawn = ax.collections[0].get_array()
    speed = shape_ds["speed_mps"].transpose("alpha", "kappa").values
    walking = (S.labels(shape_ds["outcome"]) == "walking").transpose("alpha", "kappa").values
    assert (~walking).any() and walking.any()
    np.testing.assert_array_equal(np.ma.getmaskarray(drawn).reshape(3, 3), ~walking)
    np.testing.assert_array_equal(drawn.reshape(3, 3)[walking], speed[walking])
    mark = ax.get_lines()[0]
    assert mark.get_xdata()[0] == 0.6 and mark.get_ydata()[0] == 150.0
    stroke = mark.get_path_effects()[0]
    assert to_rgb(stroke._gc["foreground"]) == (0.0, 0.0, 0.0)  # black outline on white
    assert ax.get_xlabel() == r"$\kappa = d/L$ [-]" and ax.get_ylabel() == r"$\alpha$ [deg]"
    assert fig.axes[1].get_ylabel() == "walking speed [m/s]"  # the colour bar
    fig.canvas.draw()
    assert not _overlaps(ax.get_legend().get_window_extent(), ax.get_window_extent())
    plt.close(fig)


@pytest.mark.numerics
def test_speed_surface_faces_are_the_data(shape_ds):
    """Each face of the speed surface has the value matplotlib colours it by, the mean of its finite
    corners: a failing corner (NaN) is left out, never drawn at a made-up speed."""
    fig = study.speed_surface(shape_ds)
    faces = fig.axes[0].collections[0].get_array()
    z = study.walking_values(shape_ds).values
    # matplotlib colours each face by the mean of its finite corners.
    with np.errstate(invalid="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            want = [np.nanmean(z[i:i + 2, j:j + 2]) for i in range(2) for j in range(2)]
    np.testing.assert_allclose(np.ma.filled(faces, np.nan), want, equal_nan=True)
    plt.close(fig)


@pytest.mark.numerics
def test_outcome_map_shows_each_cells_outcome_and_cause_in_distinct_colours(shape_ds):
    """Every cell's category (outcome, with the cause of a failure) is drawn; categories get
    clearly different colours (not shades of one hue); the legend lies outside the axes."""
    fig = study.outcome_map(shape_ds)
    ax = fig.axes[0]
    mesh = ax.collections[0]
    names, index = study.outcome_categories(shape_ds)
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(3, 3), index)
    out = S.labels(shape_ds["outcome"]).transpose("alpha", "kappa").values
    cause = S.labels(shape_ds["cause"]).transpose("alpha", "kappa").values
    for i in range(3):
        for j in range(3):
            want = "walking" if out[i, j] == "walking" else f"{out[i, j]}: {cause[i, j]}"
            assert names[index[i, j]] == want
    assert len(names) >= 3  # walking and two collapse causes: the colour test has teeth
    legend = ax.get_legend()
    counts = np.bincount(index.ravel())
    assert [t.get_text() for t in legend.get_texts()] == [
        f"{n} ({c} cell{'s' if c != 1 else ''})" for n, c in zip(names, counts)]
    colors = [np.array(mesh.cmap(i)[:3]) for i in range(len(names))]
    hues = rgb_to_hsv(np.array(colors))[:, 0]
    for a, b in itertools.combinations(hues, 2):
        # Hues at least 20 degrees apart: shades (lighter or darker) of one hue do not count.
        assert min(abs(a - b), 1 - abs(a - b)) > 20 / 360, (a, b)
    for patch, color in zip(legend.get_patches(), colors):
        np.testing.assert_allclose(patch.get_facecolor()[:3], color)
    fig.canvas.draw()
    assert not _overlaps(legend.get_window_extent(), ax.get_window_extent())
    plt.close(fig)


def test_fig4_file(tmp_path, shape_ds):
    """Fig. 4: surface, top view with its colour bar, outcome map; 19 x 7.5 in at 120 dpi."""
    path = tmp_path / "fig4.png"
    fig = study.fig4(shape_ds)
    assert len(fig.axes) == 4
    assert fig.axes[0].get_zlabel() == "walking speed [m/s]"
    plt.close(fig)
    study.fig4(shape_ds, path)
    with Image.open(path) as im:
        assert im.size == (19 * 120, 900)


def test_sweep_map_of_any_two_varying_axes(tmp_path, shape_ds):
    """The map of a 2-parameter sweep: speed and outcome panels labelled with units; an axis
    with one value is a fixed parameter named in the title; other shapes are refused."""
    fixed = shape_ds.expand_dims(k=[500.0])
    fig = study.sweep_map(fixed)
    speed_ax, bar, outcome_ax = fig.axes
    assert speed_ax.get_xlabel() == outcome_ax.get_xlabel() == r"$\kappa = d/L$ [-]"
    assert speed_ax.get_ylabel() == r"$\alpha$ [deg]"
    assert "k = 500.0" in fig._suptitle.get_text()
    names, index = study.outcome_categories(shape_ds)
    np.testing.assert_array_equal(np.asarray(outcome_ax.collections[0].get_array()).reshape(3, 3),
                                  index)
    plt.close(fig)
    path = tmp_path / "map.png"
    study.sweep_map(shape_ds, path)
    with Image.open(path) as im:
        assert im.size == (13 * 120, 7 * 120)
    with pytest.raises(ParameterError, match="exactly 2 axes"):
        study.sweep_map(shape_ds.isel(kappa=[0]))
    assert study.map_axes({"alpha": 3, "k": 1, "kappa": 2}) == ("alpha", "kappa")
    with pytest.raises(ParameterError, match="has 3"):
        study.map_axes({"alpha": 3, "k": 2, "kappa": 2})


def test_sweep_map_where_nothing_walks(shape_ds):
    """No walking cell: no colour scale (it would span made-up speeds), a note instead."""
    none = shape_ds.copy(deep=True)
    none["outcome"].values[:] = S.OUTCOMES.index("collapsed")
    fig = study.sweep_map(none)
    assert len(fig.axes) == 2  # speed and outcome panels, no colour bar
    assert [t.get_text() for t in fig.axes[0].texts] == ["no point walks"]
    plt.close(fig)


def test_runs_of_breaks_at_class_changes_and_failures():
    """runs_of splits a sequence into runs of one gait class and drops "not walking", so no line
    joins across a class change or a failure."""
    classes = np.array(["period-1", "period-1", "not walking", "period-1", "period-2",
                        "multi-period", "multi-period"])
    assert study.runs_of(classes) == [slice(0, 2), slice(3, 4), slice(4, 5), slice(5, 7)]


@pytest.fixture(scope="module")
def ratio_ds():
    """A real k x m_l sweep whose outcomes and gait periods are then set to a designed pattern
    (a failure, and gait-class changes), the failures' speeds and periods NaN as stored."""
    ratios = np.array([0.25, 1.0, 2.0])
    ds = S.run_sweep({"k": [200.0, 2000.0], "m_l": list(0.5 / ratios)}, {"t_end": 3.0},
                     workers=1)
    ds = ds.assign_coords(ratio=("m_l", 0.5 / ds["m_l"].values)).load()
    walking, collapsed = S.OUTCOMES.index("walking"), S.OUTCOMES.index("collapsed")
    ds["outcome"].values[:] = [[collapsed, walking, walking], [walking, walking, walking]]
    ds["gait_period"].values[:] = [[0, 1, 1], [1, 2, 0]]
    ds["speed_mps"].values[:] = [[np.nan, 0.9, 0.92], [0.8, 0.85, 0.87]]
    ds["step_period_s"].values[:] = [[np.nan, 0.42, 0.43], [0.41, 0.44, 0.45]]
    return ds


def test_mass_ratio_figure_draws_no_failure_as_data(ratio_ds):
    """Fig. 8: a line joins only walking neighbours of one gait class, so no point that does not
    walk lies on a line at a made-up speed or period; it is marked on its stiffness's row of the
    bottom panel instead, at its ratio."""
    fig = study.mass_ratio_figure(ratio_ds, None)
    speed_ax, period_ax, gait_ax, fail_ax = fig.axes
    classes = {200.0: ["not walking", "period-1", "period-1"],
               2000.0: ["period-1", "period-2", "multi-period"]}
    ratios = np.array([0.25, 1.0, 2.0])
    for ax, var in ((speed_ax, "speed_mps"), (period_ax, "step_period_s"), (gait_ax, None)):
        lines = ax.get_lines()
        assert len(lines) == 4  # k=200: one piece (P1, P1); k=2000: P1 | P2 | multi
        for line in lines:
            x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata(), dtype=float)
            assert np.isfinite(y).all()
            k = 200.0 if line.get_color() == "C0" else 2000.0
            idx = [int(np.flatnonzero(ratios == v)[0]) for v in x]
            assert {classes[k][i] for i in idx} == {next(
                c for c, m in study.GAIT_CLASSES.items() if m == line.get_marker())}
            if var is not None:
                np.testing.assert_array_equal(y, ratio_ds[var].sel(k=k).values[idx])
    # The gait panel: periods 1 and 2 at their values, "none found" (multi) on its own row 9.
    gait_y = {float(x): float(y) for line in gait_ax.get_lines()
              for x, y in zip(line.get_xdata(), line.get_ydata()) if line.get_color() == "C1"}
    assert gait_y == {0.25: 1.0, 1.0: 2.0, 2.0: 9.0}
    failed = [ln for ln in fail_ax.get_lines() if ln.get_marker() == "X"]
    assert len(failed) == 1
    assert list(failed[0].get_xdata()) == [0.25] and list(failed[0].get_ydata()) == [0]
    assert fail_ax.get_xlabel().endswith("[-]") and speed_ax.get_ylabel() == "speed [m/s]"
    plt.close(fig)
    assert study.gait_class(0, 1) == "period-1" and study.gait_class(0, 2) == "period-2"
    assert study.gait_class(0, 0) == study.gait_class(0, 4) == "multi-period"
    assert study.gait_class(S.OUTCOMES.index("collapsed"), 0) == "not walking"


# ---- animation ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def traj():
    return sw.simulate(t_end=2.0, output_rate=50)


@pytest.mark.numerics
def test_walker_geometry_is_the_models_state(traj):
    """The animation's geometry is model.geometry's for the sampled state (hubs, cable ends, rod top)
    and matches the kernel's time series (hub x, leg 0 ending on the stance foot) to 1e-12 m, rounding."""
    i = 37
    geo = animation.walker_geometry(traj, i)
    ts = traj.timeseries
    q = np.array([ts["foot_x"].values[i, 0], ts["foot_z"].values[i, 0], ts["theta"].values[i, 0],
                  ts["gamma"].values[i, 0], ts["foot_x"].values[i, 1], ts["foot_z"].values[i, 1],
                  ts["theta"].values[i, 1], ts["gamma"].values[i, 1]])
    state = sw.State(q, np.zeros(8))
    np.testing.assert_allclose(geo["hubs"], hubs(state, traj.config))
    np.testing.assert_allclose(geo["hubs"][:, 0], ts["hub_x"].values[i], atol=1e-12)
    np.testing.assert_allclose(geo["cables"], cable_endpoints(state, traj.config))
    np.testing.assert_allclose(geo["rods"][1, 1], rod_point(state, traj.config, 1, 1.5))
    # Leg 0 of each wheel ends on its stance foot.
    np.testing.assert_allclose(geo["legs"][:, 0, 1, 0], ts["foot_x"].values[i], atol=1e-12)
    np.testing.assert_allclose(geo["legs"][:, 0, 1, 1], ts["foot_z"].values[i], atol=1e-12)
    np.testing.assert_array_equal(geo["tension"], ts["tension"].values[i])


@pytest.mark.numerics
def test_draw_walker_draws_the_geometry(traj):
    """Redrawn for frame 60, the artists lie at walker_geometry's points, each cable coloured by its
    tension on tension_norm's coolwarm scale."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    norm = animation.tension_norm(traj)
    artists = animation.draw_walker(ax, traj, 10, norm=norm)
    artists = animation.draw_walker(ax, traj, 60, artists, norm)
    geo = animation.walker_geometry(traj, 60)
    for line, seg, tension in zip(artists["cables"], geo["cables"], geo["tension"]):
        np.testing.assert_array_equal(line.get_xdata(), seg[:, 0])
        np.testing.assert_array_equal(line.get_ydata(), seg[:, 1])
        np.testing.assert_allclose(line.get_color(), plt.get_cmap("coolwarm")(norm(tension)))
    np.testing.assert_array_equal(artists["rods"][0].get_ydata(), geo["rods"][0][:, 1])
    plt.close(fig)


def test_animate_writes_one_frame_per_sample(tmp_path, traj):
    """A 0.6 s GIF at 10 fps holds frame_indices' 0.6 x 10 + 1 = 7 frames; a run without a time
    series (output_rate = 0) is refused."""
    path = animation.animate(traj, tmp_path / "w.gif", seconds=0.6, fps=10, dpi=40)
    frames = animation.frame_indices(traj, 0.6, 10)
    with Image.open(path) as im:
        assert im.n_frames == len(frames) == 7
    with pytest.raises(ValueError, match="output_rate"):
        animation.animate(sw.simulate(t_end=0.5, output_rate=0), tmp_path / "x.gif")


def test_frame_indices_window_and_pace(traj):
    """The window start..stop played in ``duration`` at ``fps``: (stop - start) / duration / fps
    simulated seconds per frame, both ends included; a series too coarse for that is refused."""
    # 0.4 s in 2 s at 10 fps: 0.02 s per frame, one 50 Hz sample each, 21 frames.
    idx = animation.frame_indices(traj, fps=10, start=1.0, stop=1.4, duration=2.0)
    t = traj.timeseries["time"].values[idx]
    np.testing.assert_allclose(t, np.linspace(1.0, 1.4, 21), atol=1e-12)
    with pytest.raises(ParameterError, match="output_rate >= 100"):
        animation.frame_indices(traj, fps=10, start=1.0, stop=1.4, duration=4.0)
    with pytest.raises(ParameterError, match="window"):
        animation.frame_indices(traj, start=1.5, stop=1.2)


def test_animate_gif_frames_and_pace(tmp_path, traj):
    """A GIF of the window 1.0..1.5 s at 10 fps, real time: 6 frames of 100 ms each."""
    path = animation.animate(traj, tmp_path / "w.gif", fps=10, dpi=40, start=1.0, stop=1.5)
    with Image.open(path) as im:
        assert im.n_frames == 6
        assert im.info["duration"] == 100
        assert im.size == (round(6.4 * 40), round(4.2 * 40))


def test_animation_formats(tmp_path, traj, monkeypatch):
    """.gif and .mp4 only; .mp4 without ffmpeg is refused, suggesting .gif."""
    with pytest.raises(ParameterError, match=".gif or .mp4"):
        animation.check_output(tmp_path / "w.avi")
    monkeypatch.setattr(animation, "ffmpeg_available", lambda: False)
    with pytest.raises(ParameterError, match="ffmpeg.*gif"):
        animation.animate(traj, tmp_path / "w.mp4")
    assert not (tmp_path / "w.mp4").exists()


def test_animate_mp4_frames(tmp_path, traj):
    """With ffmpeg (imageio-ffmpeg's here), the MP4 holds one frame per time sample shown."""
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    if not animation.ffmpeg_available():
        pytest.skip("no ffmpeg")
    path = animation.animate(traj, tmp_path / "w.mp4", fps=10, dpi=40, start=1.0, stop=1.5)
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == 6

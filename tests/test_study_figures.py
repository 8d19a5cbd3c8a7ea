"""The study figures (Fig. 4, the outcome map, Fig. 8) and the animation draw the data given."""

import numpy as np
import pytest
from PIL import Image

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.model.geometry import cable_endpoints, hubs, rod_point
from spinewalk.plots import animation, figures
from spinewalk.studies import sweep as S


@pytest.fixture(scope="module")
def shape_ds():
    # 175 deg collapses, the others walk: both kinds of cell on a 3 x 3 grid.
    return S.run_sweep({"alpha": [140.0, 150.0, 175.0], "kappa": [0.2, 0.6, 0.8]},
                       {"t_end": 6.0}, workers=1)


def test_speed_map_draws_walking_speeds_and_blanks_the_rest(shape_ds):
    fig = figures.speed_map(shape_ds, marks=[("p", 0.6, 150.0, "ws")])
    mesh = fig.axes[0].collections[0]
    drawn = mesh.get_array()
    speed = shape_ds["speed_mps"].transpose("alpha", "kappa").values
    walking = (S.labels(shape_ds["outcome"]) == "walking").transpose("alpha", "kappa").values
    assert (~walking).any() and walking.any()
    np.testing.assert_array_equal(np.ma.getmaskarray(drawn).reshape(3, 3), ~walking)
    np.testing.assert_array_equal(drawn.reshape(3, 3)[walking], speed[walking])
    mark = fig.axes[0].get_lines()[0]
    assert mark.get_xdata()[0] == 0.6 and mark.get_ydata()[0] == 150.0


def test_speed_surface_faces_are_the_data(shape_ds):
    fig = figures.speed_surface(shape_ds)
    faces = fig.axes[0].collections[0].get_array()
    z = figures.walking_values(shape_ds).values
    # matplotlib colours each face by the mean of its finite corners.
    with np.errstate(invalid="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            want = [np.nanmean(z[i:i + 2, j:j + 2]) for i in range(2) for j in range(2)]
    np.testing.assert_allclose(np.ma.filled(faces, np.nan), want, equal_nan=True)


def test_outcome_map_shows_each_cells_outcome_and_cause(shape_ds):
    fig = figures.outcome_map(shape_ds)
    mesh = fig.axes[0].collections[0]
    names, index = figures.outcome_categories(shape_ds)
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(3, 3), index)
    out = S.labels(shape_ds["outcome"]).transpose("alpha", "kappa").values
    cause = S.labels(shape_ds["cause"]).transpose("alpha", "kappa").values
    for i in range(3):
        for j in range(3):
            want = "walking" if out[i, j] == "walking" else f"{out[i, j]}: {cause[i, j]}"
            assert names[index[i, j]] == want
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    counts = np.bincount(index.ravel())
    assert legend == [f"{n} ({c} cell{'s' if c != 1 else ''})" for n, c in zip(names, counts)]


def test_fig4_file(tmp_path, shape_ds):
    """Fig. 4 is three panels (surface, top view with its colour bar, outcome map) at 18 x 6.5 in,
    120 dpi."""
    path = tmp_path / "fig4.png"
    fig = figures.fig4(shape_ds, path)
    assert len(fig.axes) == 4
    assert fig.axes[0].name == "3d"
    assert_png(path, png_size((18, 6.5), 120), min_ink=0.05)


def test_mass_ratio_figure_draws_each_stiffness(tmp_path):
    ratios = np.array([0.25, 1.0, 2.0])
    ds = S.run_sweep({"k": [200.0, 2000.0], "m_l": list(0.5 / ratios)}, {"t_end": 6.0},
                     workers=1)
    ds = ds.assign_coords(ratio=("m_l", 0.5 / ds["m_l"].values))
    fig = figures.mass_ratio_figure(ds, None)
    speed_ax, period_ax, gait_ax = fig.axes
    lines = [ln for ln in speed_ax.get_lines() if ln.get_linestyle() == "-"]
    assert len(lines) == 2
    for line, k in zip(lines, [200.0, 2000.0]):
        row = ds.sel(k=k).sortby("ratio")
        walking = (S.labels(row["outcome"]) == "walking").values
        np.testing.assert_array_equal(line.get_xdata(), row["ratio"].values)
        np.testing.assert_array_equal(line.get_ydata(),
                                      np.where(walking, row["speed_mps"].values, np.nan))
    first = [ln for ln in period_ax.get_lines() if ln.get_linestyle() == "-"][0]
    row = ds.sel(k=200.0).sortby("ratio")
    walking = (S.labels(row["outcome"]) == "walking").values
    np.testing.assert_array_equal(first.get_ydata(),
                                  np.where(walking, row["step_period_s"].values, np.nan))
    assert figures.gait_class(0, 1) == "period-1" and figures.gait_class(0, 2) == "period-2"
    assert figures.gait_class(0, 0) == figures.gait_class(0, 4) == "multi-period"
    assert figures.gait_class(S.OUTCOMES.index("collapsed"), 0) == "not walking"


# ---- animation ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def traj():
    return sw.simulate(t_end=2.0, output_rate=50)


def test_walker_geometry_is_the_models_state(traj):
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


def test_draw_walker_draws_the_geometry(traj):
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
    path = animation.animate(traj, tmp_path / "w.gif", seconds=0.6, fps=10, dpi=40)
    frames = animation.frame_indices(traj, 0.6, 10)
    with Image.open(path) as im:
        assert im.n_frames == len(frames) == 7
    with pytest.raises(ValueError, match="output_rate"):
        animation.animate(sw.simulate(t_end=0.5, output_rate=0), tmp_path / "x.gif")

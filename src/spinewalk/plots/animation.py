"""An animation of a run: wheels, legs, rods and the four cables coloured by their tension; for an
actuated spine each cable's width and a line of text show its actuator's stroke.

:func:`walker_geometry` gives the drawn segments of one time sample (from the run's time series and
:mod:`spinewalk.geometry`, so the picture is the model's state, not a redrawing of it);
:func:`draw_walker` puts them on Axes; :func:`animate` writes a GIF (matplotlib's Pillow writer)
or an MP4 (its FFmpeg writer: ffmpeg on the PATH, or the one of the optional ``imageio-ffmpeg``
package, ``pip install spinewalk[video]``). The camera follows the hubs down the slope.

The ground is the run's own (:func:`spinewalk.plots.ground.ground_lines`): the plain slope as a
straight line, a terrain profile as its polyline over the x range the run covered, the step
terrain as one short segment per foothold in the wheel's colour (rear blue, front red).
:func:`walker_snapshot` draws one sample on its ground with the hubs' paths and the footholds
before it, the panel ``spinewalk simulate --plot`` adds for a run on uneven ground.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402

from ..model.geometry import (  # noqa: E402
    CABLES,
    State,
    cable_endpoints,
    extra_cable_points,
    hubs,
    rod_point,
)
from ..model.params import ParameterError  # noqa: E402
from .ground import SLOPE_EXTENT_M, WHEEL_COLORS, draw_ground, footholds, is_flat, run_extent  # noqa: E402
from .style import ending, require_timeseries  # noqa: E402

FORMATS = (".gif", ".mp4")
FRAME_TOL = 1e-9  # [s]: a frame time this close to the window's end still gets a frame
RATE_TOL = 1e-9  # relative: rounding in (stop - start) / duration / fps is no coarser series

TENSION_CMAP = "coolwarm"  # blue: the cable pushes (linear cables can), red: it pulls
CABLE_WIDTH = 2.2  # line width of a cable at zero stroke [points]
STROKE_WIDTH = 1.6  # extra width of a cable reeled in by its full amplitude (thinner: paid out)
STROKE_LABELS = ("top", "front", "bottom", "rear")


def walker_geometry(traj, i: int) -> dict[str, np.ndarray]:
    """Segments of time sample ``i``: ``legs`` (2, N, 2, 2) hub to foot of every leg of the rear
    and front wheel, ``rods`` (2, 2, 2) hub to top, ``cables`` (4, 2, 2) in CABLES order,
    ``hubs`` (2, 2), ``tension`` (4,) [N], ``stroke`` (4,) [m], ``time`` [s], and the extra
    cables' ``extra_cables`` (n, 2, 2) and ``extra_tension`` (n,) [N]."""
    ts, config = traj.timeseries, traj.config
    w = config.walker
    theta, gamma = ts["theta"].values[i], ts["gamma"].values[i]
    fx, fz = ts["foot_x"].values[i], ts["foot_z"].values[i]
    q = np.array([fx[0], fz[0], theta[0], gamma[0], fx[1], fz[1], theta[1], gamma[1]])
    state = State(q, np.zeros(8))
    hub = hubs(state, config)
    legs = np.empty((2, w.N, 2, 2))
    for wheel in range(2):
        # Leg j points from the hub to its foot at theta + 2 j pi/N (j = 0: the stance leg).
        angles = theta[wheel] + 2 * np.arange(w.N) * w.alpha0
        legs[wheel, :, 0] = hub[wheel]
        legs[wheel, :, 1, 0] = hub[wheel, 0] - w.R * np.sin(angles)
        legs[wheel, :, 1, 1] = hub[wheel, 1] - w.R * np.cos(angles)
    rods = np.array([[hub[wheel], rod_point(state, config, wheel, w.L)] for wheel in range(2)])
    return {"legs": legs, "rods": rods, "cables": cable_endpoints(state, config), "hubs": hub,
            "tension": ts["tension"].values[i], "stroke": ts["stroke"].values[i],
            "time": float(ts["time"].values[i]),
            "extra_cables": extra_cable_points(state, config),
            "extra_tension": (ts["extra_tension"].values[i] if "extra_tension" in ts
                              else np.zeros(0))}


def cable_widths(traj, stroke: np.ndarray) -> np.ndarray:
    """Line widths of the four cables: CABLE_WIDTH, wider by up to STROKE_WIDTH as a cable is
    reeled in (u < 0) by its largest amplitude, narrower as it is paid out."""
    top = max((abs(a) for a in traj.config.actuation.amplitudes), default=0.0)
    if top <= 0:
        return np.full(4, CABLE_WIDTH)
    return np.clip(CABLE_WIDTH - STROKE_WIDTH * np.asarray(stroke) / top, 0.6, None)


def stroke_text(stroke: np.ndarray) -> str:
    """"stroke [mm]: top +1.2  front 0.0 ..." for the label of a driven run."""
    return "stroke [mm]: " + "  ".join(f"{n} {1e3 * u:+.1f}" for n, u in zip(STROKE_LABELS, stroke))


def tension_norm(traj) -> TwoSlopeNorm:
    """Colour scale of the tensions over the whole run, centred on zero."""
    t = traj.timeseries["tension"].values
    top = float(np.nanmax(np.abs(t))) if t.size else 1.0
    top = top if top > 0 else 1.0
    return TwoSlopeNorm(vcenter=0.0, vmin=-top, vmax=top)


def draw_walker(ax, traj, i: int, artists: dict | None = None, norm=None,
                half_width: float = 2.0) -> dict:
    """Draw (or, given ``artists`` from an earlier call, update) sample ``i`` on ``ax``.

    The ground is drawn once, with the first call (``artists["ground"]``): the plain slope as the
    straight line it always was, uneven ground as :func:`~spinewalk.plots.ground.draw_ground`
    draws it over the x range the whole run covers (so the camera never leaves it)."""
    geo = walker_geometry(traj, i)
    norm = norm or tension_norm(traj)
    cmap = plt.get_cmap(TENSION_CMAP)
    if artists is None:
        if is_flat(traj):
            phi = traj.config.walker.phi
            x = np.array([-SLOPE_EXTENT_M, SLOPE_EXTENT_M])
            ground = [ax.plot(x, -x * math.tan(phi), color="0.35", lw=1.5)[0]]
        else:
            ground = draw_ground(ax, traj, *run_extent(traj, half_width + traj.config.walker.R))
        artists = {
            "ground": ground,
            "legs": [ax.plot([], [], color=c, lw=1.4)[0] for c in ("0.25", "0.45")
                     for _ in range(traj.config.walker.N)],
            "rods": [ax.plot([], [], color="k", lw=3, solid_capstyle="round")[0]
                     for _ in range(2)],
            "cables": [ax.plot([], [], lw=2.2)[0] for _ in CABLES],
            "extra_cables": [ax.plot([], [], lw=1.6, ls="--")[0]
                             for _ in traj.config.spine.extra_cable],
            "hubs": ax.plot([], [], "o", color="k", ms=6)[0],
            "label": ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, va="top"),
        }
        ax.set_aspect("equal")
        ax.set_xlabel("x [m] (downhill)")
        ax.set_ylabel("z [m]")
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        pushing = " (< 0: pushing)" if traj.config.spine.cable == "linear" else ""
        ax.figure.colorbar(sm, ax=ax, label=f"cable tension [N]{pushing}", shrink=0.8)
    n_legs = traj.config.walker.N
    for wheel in range(2):
        for j in range(n_legs):
            seg = geo["legs"][wheel, j]
            artists["legs"][wheel * n_legs + j].set_data(seg[:, 0], seg[:, 1])
        artists["rods"][wheel].set_data(geo["rods"][wheel][:, 0], geo["rods"][wheel][:, 1])
    driven = traj.config.actuation.driven
    widths = cable_widths(traj, geo["stroke"])
    for line, seg, tension, width in zip(artists["cables"], geo["cables"], geo["tension"], widths):
        line.set_data(seg[:, 0], seg[:, 1])
        line.set_color(cmap(norm(tension)))
        line.set_linewidth(width)
    for line, seg, tension in zip(artists["extra_cables"], geo["extra_cables"],
                                  geo["extra_tension"]):
        line.set_data(seg[:, 0], seg[:, 1])
        line.set_color(cmap(norm(tension)))
    artists["hubs"].set_data(geo["hubs"][:, 0], geo["hubs"][:, 1])
    label = f"t = {geo['time']:.2f} s"
    artists["label"].set_text(label + ("\n" + stroke_text(geo["stroke"]) if driven else ""))
    cx, cz = geo["hubs"].mean(axis=0)
    ax.set_xlim(cx - half_width, cx + half_width)
    ax.set_ylim(cz - 1.0, cz + traj.config.walker.L + 0.4)
    return artists


SNAPSHOT_MARGIN_M = 0.3  # room around the legs and rods in a snapshot [m]


def walker_snapshot(traj, ax=None, seconds: float = 3.0, i: int | None = None):
    """The walker at time sample ``i`` (default: the last) on the run's ground
    (:func:`draw_walker`), with the hubs' paths over the ``seconds`` before it (rear blue, front
    red) and, on the step terrain, the footholds placed then (dots). The view is wide enough for
    those paths. Returns the Figure."""

    require_timeseries(traj)
    ts = traj.timeseries
    t = ts["time"].values
    i = len(t) - 1 if i is None else i
    part = (t >= t[i] - seconds) & (t <= t[i])
    hub_x, hub_z = ts["hub_x"].values[part], ts["hub_z"].values[part]
    w = traj.config.walker
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.2), constrained_layout=True)
    draw_walker(ax, traj, i)
    # The view holds the hubs' paths with a wheel's reach around them, and the walker drawn.
    geo = walker_geometry(traj, i)
    drawn = np.concatenate([geo["legs"].reshape(-1, 2), geo["rods"].reshape(-1, 2),
                            np.column_stack([hub_x.ravel(), hub_z.ravel() - w.R]),
                            np.column_stack([hub_x.ravel(), hub_z.ravel() + w.R])])
    lo, hi = drawn.min(axis=0) - SNAPSHOT_MARGIN_M, drawn.max(axis=0) + SNAPSHOT_MARGIN_M
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    for wheel in range(2):
        ax.plot(hub_x[:, wheel], hub_z[:, wheel], color=WHEEL_COLORS[wheel], lw=0.8, alpha=0.7,
                zorder=1)
    placed_then = [f for f in footholds(traj) if t[i] - seconds <= f.t <= t[i]]
    for wheel in range(2):
        placed = [f for f in placed_then if f.wheel == wheel]
        ax.plot([f.x for f in placed], [f.z for f in placed], "o", color=WHEEL_COLORS[wheel],
                ms=3, zorder=3)
    ax.set_title(f"the walker at t = {t[i]:.2f} s on its ground, hub paths over the "
                 f"{seconds:g} s before", fontsize=9)
    return ax.figure


def ffmpeg_available() -> bool:
    """Whether matplotlib can write MP4: ffmpeg on the PATH (or rcParams' animation.ffmpeg_path),
    else the binary of the optional imageio-ffmpeg package, which is then made matplotlib's."""
    if FFMpegWriter.isAvailable():
        return True
    try:
        import imageio_ffmpeg  # optional: pip install spinewalk[video]
    except ImportError:
        return False
    exe = imageio_ffmpeg.get_ffmpeg_exe()
    if not exe or shutil.which(exe) is None:
        return False
    matplotlib.rcParams["animation.ffmpeg_path"] = exe
    return FFMpegWriter.isAvailable()


def check_output(path: str | Path) -> Path:
    """ParameterError unless ``path`` is a .gif or an .mp4 this machine can write (before any
    work is done)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ParameterError(f"the animation must end in .gif or .mp4, got '{path.name}'")
    if suffix == ".mp4" and not ffmpeg_available():
        raise ParameterError("writing .mp4 needs ffmpeg, which was not found: install it (on the "
                             "PATH), or pip install 'spinewalk[video]' (imageio-ffmpeg), or "
                             "write a .gif instead")
    return path


def frame_indices(traj, seconds: float = 3.0, fps: float = 20.0, *, start: float | None = None,
                  stop: float | None = None, duration: float | None = None) -> np.ndarray:
    """The time samples shown, one per frame: the window ``start``..``stop`` [s of simulated
    time] (default: the last ``seconds`` of the time series) played in ``duration`` seconds
    (default: the window's length, real time) at ``fps`` frames per second.

    ParameterError when the run has no time series, the window is empty or outside it, or the
    series is too coarse to give every frame its own sample (raise output_rate)."""
    t = traj.timeseries["time"].values
    if len(t) < 2:
        raise ParameterError("the run has no time series to animate (simulate with "
                             "output_rate > 0)")
    if fps <= 0 or (duration is not None and duration <= 0):
        raise ParameterError("fps and duration must be positive")
    lo = max(t[0], t[-1] - seconds) if start is None else start
    hi = t[-1] if stop is None else min(stop, t[-1])
    if not (t[0] - FRAME_TOL <= lo < hi):
        raise ParameterError(f"the window {lo:g}..{hi:g} s holds no time of the run's time series "
                             f"({t[0]:g}..{t[-1]:g} s, ending with {ending(traj)})")
    duration = hi - lo if duration is None else duration
    step = (hi - lo) / duration / fps  # simulated seconds per frame
    times = lo + step * np.arange(int(math.floor((hi - lo) / step + FRAME_TOL)) + 1)
    index = np.clip(np.searchsorted(t, times - FRAME_TOL), 0, len(t) - 1)
    dt = t[1] - t[0]
    if len(index) > 1 and step < dt * (1 - RATE_TOL):
        raise ParameterError(f"{fps:g} frames per second over {duration:g} s need a sample every "
                             f"{step:.4g} s of the run; its time series has one every {dt:.4g} s: "
                             f"simulate with output_rate >= {math.ceil((1 - RATE_TOL) / step)}")
    return index


def animate(traj, path: str | Path, seconds: float = 3.0, fps: float = 20.0, dpi: int = 80, *,
            start: float | None = None, stop: float | None = None,
            duration: float | None = None) -> Path:
    """A GIF or MP4 (by ``path``'s suffix) of ``traj``, which needs a time series: the window
    and the pace of :func:`frame_indices`. Returns ``path``."""
    path = check_output(path)
    frames = frame_indices(traj, seconds, fps, start=start, stop=stop, duration=duration)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    norm = tension_norm(traj)
    artists = draw_walker(ax, traj, int(frames[0]), norm=norm)
    c = traj.config
    ax.set_title(f"alpha = {c.spine.alpha:g} deg, kappa = {c.spine.kappa:.3g}, "
                 f"k = {c.spine.k:g} N/m: {ending(traj)}", fontsize=9)

    def update(i):
        draw_walker(ax, traj, int(i), artists, norm)
        return []

    writer = PillowWriter(fps=fps) if path.suffix.lower() == ".gif" else FFMpegWriter(fps=fps)
    anim = FuncAnimation(fig, update, frames=frames, blit=False)
    anim.save(path, writer=writer, dpi=dpi)
    plt.close(fig)
    return path

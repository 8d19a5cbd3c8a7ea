"""The ground a run walked on, as lines to draw (docs/model.md, "Uneven ground").

:func:`ground_lines` is the one source of the ground in every picture of a run: the animation and
``spinewalk simulate --plot`` (:func:`draw_ground`, matplotlib) and the explorer's walker view
(Bokeh). It reads the ground from the run's own packed model vector (``traj.raw.model``: the
terrain as far as the run needed it; a run without one is packed again from its configuration),
so the picture is the ground the kernel integrated on, not a redrawing of it:

- the plain slope: one straight line ``z = -x tan(phi)`` from ``x_lo`` to ``x_hi``;
- a terrain profile (random terrain or ``terrain_file``): one polyline ``z = -x tan(phi) + h(x)``
  through ``x_lo``, every knot inside ``(x_lo, x_hi)`` and ``x_hi``. ``h`` is straight between its
  knots and constant beyond the ends, so the polyline is the ground itself, exact at the knots;
- the step terrain (``terrain = steps``): there is no one ground line. Each wheel walks on the line
  through its stance foot parallel to the slope, ``z = -x tan(phi) + offset``, a new offset at each
  forward touchdown. Each foothold (:func:`footholds`: a wheel's stance foot at the start and after
  each touchdown) gets one short segment of that line, one leg spacing (``step_length``) long and
  centred on the foot, tagged with its wheel (0 rear, 1 front: drawn in the wheel's colour,
  ``WHEEL_COLORS``). The offsets are the kernel's: the model vector's draws replayed over the
  run's touchdowns in order (a forward touchdown puts the foot on the line drawn at the wheel's
  previous forward touchdown and draws the next; a backward one puts it back on the previous
  foot's line), so every foot placed lies on its segment.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import _kernel as K
from ..model.packing import pack
from ..model.terrain import Ground

#: The plain slope is drawn this far either side of x = 0 [m], past any view (as it always was).
SLOPE_EXTENT_M = 1e3
#: Wheel colours (rear, front) of the step terrain's segments, as the explorer draws its wheels.
WHEEL_COLORS = ("#1f77b4", "#d62728")
GROUND_COLOR = "0.35"
GROUND_WIDTH = 1.5  # [points]


class GroundLine(NamedTuple):
    """One polyline of the ground: ``x``, ``z`` [m], and the wheel (0 rear, 1 front) whose ground
    it is, or None for a ground both wheels share (the slope, a terrain profile)."""

    x: np.ndarray
    z: np.ndarray
    wheel: int | None


class Foothold(NamedTuple):
    """A stance foot placed on the step terrain: by ``wheel`` (0 rear, 1 front) at time ``t`` [s]
    (0 at the start), at ``x``, ``z`` [m], on the line ``offset`` [m] above the slope line,
    ``direction`` +1 after a forward touchdown, -1 after a backward one, 0 at the start."""

    wheel: int
    t: float
    x: float
    z: float
    offset: float
    direction: int


def run_model(traj) -> np.ndarray:
    """The run's packed model vector (layout ``P_*``, its ground included): the one the kernel
    ran on, or, for a trajectory that does not carry it, the one its configuration packs."""
    model = getattr(traj.raw, "model", None)
    return pack(traj.config).model if model is None else np.asarray(model)


def terrain_code(traj) -> float:
    """Which ground the run walked on: ``K.TERRAIN_SLOPE``, ``TERRAIN_PROFILE`` or
    ``TERRAIN_STEPS``."""
    return float(run_model(traj)[K.P_TERRAIN])


def is_flat(traj) -> bool:
    """Whether the run walked on the plain slope (drawn exactly as it always was)."""
    return terrain_code(traj) == K.TERRAIN_SLOPE


def profile_ground(model: np.ndarray) -> Ground:
    """The :class:`~spinewalk.model.terrain.Ground` of a model vector: its profile's knots, or the
    plain slope when it has none (the slope and the step terrain)."""
    phi = float(model[K.P_PHI])
    if model[K.P_TERRAIN] != K.TERRAIN_PROFILE:
        return Ground.slope(phi)
    n = int(model[K.P_N_GROUND])
    knots = model[K.P_GROUND:K.P_GROUND + 2 * n]
    return Ground(phi, np.array(knots[:n]), np.array(knots[n:]))


def footholds(traj) -> list[Foothold]:
    """The step terrain's footholds of a run, in time order (none on any other ground): each
    wheel's stance foot at the start, on the plain slope (offset 0), then the new foot of every
    touchdown (the events table's feet after it) with the offset of the line it landed on.

    The offsets replay the kernel's bookkeeping (``_kernel.ground.step_onto``) from the model
    vector's draws, rear's then front's, over the touchdowns in order; the replay's final offsets
    are the run state's at the end (``traj.raw.data_final``, D_OFFSET)."""
    model = run_model(traj)
    if model[K.P_TERRAIN] != K.TERRAIN_STEPS:
        return []
    n = int(model[K.P_N_GROUND])
    draws = [model[K.P_GROUND + half * n:K.P_GROUND + (half + 1) * n] for half in (K.REAR, K.FRONT)]
    # Per wheel, as packed at the start (model.packing): on the plain slope, the first draw taken.
    offset, prev = [0.0, 0.0], [0.0, 0.0]
    nxt = [float(d[0]) if n else 0.0 for d in draws]
    taken = [1, 1]
    feet0 = traj.start.reduced()[1]
    out = [Foothold(half, 0.0, float(feet0[2 * half]), float(feet0[2 * half + 1]), 0.0, 0)
           for half in (K.REAR, K.FRONT)]
    for ev in traj.raw.events:
        half, step = int(ev[K.EV_WHEEL]), int(ev[K.EV_DIR])
        if step == K.FORWARD:
            prev[half], offset[half] = offset[half], nxt[half]
            k = taken[half]
            nxt[half] = float(draws[half][k]) if k < n else 0.0
            taken[half] = k + 1
        else:
            nxt[half], offset[half] = offset[half], prev[half]
        foot = ev[K.EV_FEET_AFTER + 2 * half:K.EV_FEET_AFTER + 2 * half + 2]
        out.append(Foothold(half, float(ev[K.EV_T]), float(foot[0]), float(foot[1]),
                            offset[half], step))
    return out


def ground_lines(traj, x_lo: float, x_hi: float) -> list[GroundLine]:
    """The ground of ``traj``'s run between ``x_lo`` and ``x_hi`` [m] as polylines (module
    docstring): one line shared by both wheels (the slope, a profile), or the step terrain's
    segments, one per foothold whose segment reaches into the range, each tagged with its wheel."""
    if not x_lo < x_hi:
        raise ValueError(f"the ground is drawn over x_lo < x_hi; got {x_lo!r}, {x_hi!r}")
    model = run_model(traj)
    ground = profile_ground(model)
    if model[K.P_TERRAIN] == K.TERRAIN_STEPS:
        tan_phi = np.tan(float(model[K.P_PHI]))
        half_len = traj.config.walker.step_length / 2
        lines = []
        for f in footholds(traj):
            lo, hi = max(f.x - half_len, x_lo), min(f.x + half_len, x_hi)
            if lo < hi:
                x = np.array([lo, hi])
                lines.append(GroundLine(x, -x * tan_phi + f.offset, f.wheel))
        return lines
    inside = ground.x[(ground.x > x_lo) & (ground.x < x_hi)]
    x = np.concatenate([[x_lo], inside, [x_hi]])
    return [GroundLine(x, ground.height(x), None)]


def run_extent(traj, margin: float) -> tuple[float, float]:
    """The x range [m] a run's walker covered (its hubs and feet over the time series, its
    footholds, the start and the end), widened by ``margin`` [m] either side."""
    feet0 = traj.start.reduced()[1]
    feet1 = traj.raw.data_final[K.D_FEET:K.D_FEET + K.N_FEET]
    xs = [feet0[0::2], feet1[0::2], traj.raw.out_feet[:, 0::2].ravel(),
          traj.raw.events[:, K.EV_FEET_AFTER:K.EV_FEET_AFTER + 4:2].ravel()]
    ts = traj.timeseries
    if ts.sizes.get("time", 0):
        xs.append(ts["hub_x"].values.ravel())
    x = np.concatenate(xs)
    x = x[np.isfinite(x)]
    return float(x.min()) - margin, float(x.max()) + margin


def draw_ground(ax, traj, x_lo: float, x_hi: float, color=GROUND_COLOR,
                lw: float = GROUND_WIDTH) -> list:
    """Draw :func:`ground_lines` on matplotlib ``ax``: a shared line as one ``Line2D`` in
    ``color``, the step terrain's segments as one ``LineCollection`` in the wheels' colours.
    Returns the artists (their data are the polylines)."""
    lines = ground_lines(traj, x_lo, x_hi)
    if lines and lines[0].wheel is None:
        return [ax.plot(line.x, line.z, color=color, lw=lw)[0] for line in lines]
    from matplotlib.collections import LineCollection

    segments = [np.column_stack([line.x, line.z]) for line in lines]
    collection = LineCollection(segments, colors=[WHEEL_COLORS[line.wheel] for line in lines],
                                linewidths=lw, capstyle="butt")
    ax.add_collection(collection)
    return [collection]

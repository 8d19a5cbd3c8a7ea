"""The ground under the walker (docs/model.md, "Uneven ground").

The ground is the line ``z = G(x) = -x tan(phi) + h(x)``: the slope plus a terrain profile ``h``,
piecewise linear through knots ``(x_k, h_k)`` and constant beyond the first and the last knot
(``numpy.interp``). Without knots it is the plain slope. The knots come from a seeded random
draw (:func:`random_knots`) or from a CSV file (:func:`read_profile`). The step terrain
(``terrain = steps``) has no profile: each forward touchdown of wheel i meets the slope line
shifted by ``sigma zeta_{i,k}`` (:func:`step_offsets`).

Everything here is plain numpy, for the kernel's packing, the figures and the tests.
"""

from __future__ import annotations

import csv
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .params import Config, ParameterError

#: The draws of the step terrain for wheel i come from ``default_rng([terrain_seed, i])``.
REAR_STREAM, FRONT_STREAM = 0, 1


def random_knots(sigma: float, dx: float, seed: int, x_first: float, x_reach: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The random terrain's knots from ``x_first`` to at least ``x_reach`` [m].

    ``x_k = x_first + k dx`` and ``h_k = sigma z_k`` with ``z = default_rng(seed).standard_normal(n)``,
    except ``h_0 = 0``. The draws are prefix-stable: a longer terrain starts with the same knots.
    """
    n = max(2, int(math.ceil((x_reach - x_first) / dx)) + 2)
    z = np.random.default_rng(seed).standard_normal(n)
    x = x_first + dx * np.arange(n)
    h = sigma * z
    h[0] = 0.0
    return x, h


def step_offsets(sigma: float, seed: int, wheel: int, n: int) -> np.ndarray:
    """The first ``n`` ground offsets [m] that wheel ``wheel`` (0 rear, 1 front) meets at its
    forward touchdowns on the step terrain: ``sigma * zeta_{i,k}``, the draws of
    ``default_rng([seed, wheel]).standard_normal()`` one at a time (the same as one batch)."""
    return sigma * np.random.default_rng([seed, wheel]).standard_normal(n)


def read_profile(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The knots ``(x, h)`` [m] of a terrain CSV file with the header ``x,h`` (read once per
    version of the file: its path, size and modification time).

    Raises ParameterError naming the file (and the line) when it cannot be read, lacks a column,
    holds a value that is not a finite number, or its ``x`` is not strictly increasing.
    """
    path = Path(path)
    where = f"terrain_file {str(path)!r}"
    try:
        st = path.resolve().stat()
    except FileNotFoundError:
        raise ParameterError(f"{where}: no such file") from None
    except OSError as err:
        raise ParameterError(f"{where} cannot be read: {err}") from None
    x, h = _read_profile(str(path.resolve()), st.st_size, st.st_mtime_ns, where)
    return x.copy(), h.copy()


@functools.lru_cache(maxsize=8)
def _read_profile(path: str, size: int, mtime_ns: int, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise ParameterError(f"{where} cannot be read: {err}") from None
    rows = list(csv.reader(text.splitlines()))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise ParameterError(f"{where} is empty: expected a header 'x,h' and one row per knot")
    header = [cell.strip() for cell in rows[0]]
    missing = [name for name in ("x", "h") if name not in header]
    if missing:
        raise ParameterError(f"{where}: no column {' or '.join(repr(m) for m in missing)} in its "
                             f"header {','.join(header)!r}; expected the header 'x,h' [m]")
    ix, ih = header.index("x"), header.index("h")
    xs, hs = [], []
    for line, row in enumerate(rows[1:], start=2):
        try:
            x, h = float(row[ix]), float(row[ih])
        except (IndexError, ValueError):
            raise ParameterError(f"{where}, line {line}: expected two numbers x,h; got "
                                 f"{','.join(row)!r}") from None
        if not (math.isfinite(x) and math.isfinite(h)):
            raise ParameterError(f"{where}, line {line}: x and h must be finite; got "
                                 f"{','.join(row)!r}")
        xs.append(x)
        hs.append(h)
    if len(xs) < 2:
        raise ParameterError(f"{where}: needs at least two knots (rows after the header); "
                             f"got {len(xs)}")
    x = np.array(xs)
    bad = np.nonzero(np.diff(x) <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise ParameterError(f"{where}, line {k + 3}: x must be strictly increasing; "
                             f"x = {x[k + 1]:g} follows x = {x[k]:g}")
    return x, np.array(hs)


@dataclass(frozen=True)
class Ground:
    """The ground line ``z = -x tan(phi) + h(x)`` with ``h`` through the knots (none: the slope)."""

    phi: float
    x: np.ndarray
    h: np.ndarray

    @classmethod
    def slope(cls, phi: float) -> Ground:
        return cls(phi, np.empty(0), np.empty(0))

    @property
    def flat(self) -> bool:
        """Whether this is the plain slope (no terrain profile)."""
        return self.x.size == 0

    def profile(self, x) -> np.ndarray:
        """h(x) [m]: the terrain above the slope line."""
        x = np.asarray(x, dtype=float)
        if self.flat:
            return np.zeros_like(x)
        return np.interp(x, self.x, self.h)

    def height(self, x) -> np.ndarray:
        """G(x) [m]: the ground's height."""
        x = np.asarray(x, dtype=float)
        return -x * math.tan(self.phi) + self.profile(x)

    def gradient(self, x) -> np.ndarray:
        """G'(x): the slope of the segment under x (at a knot the segment to its right; beyond
        the ends the terrain is flat, -tan(phi))."""
        x = np.asarray(x, dtype=float)
        out = np.full_like(x, -math.tan(self.phi))
        if self.flat:
            return out
        k = np.searchsorted(self.x, x, side="right") - 1
        inside = (k >= 0) & (k < self.x.size - 1)
        kk = k[inside]
        out[inside] += (self.h[kk + 1] - self.h[kk]) / (self.x[kk + 1] - self.x[kk])
        return out


def check_start_on_slope(x: np.ndarray, h: np.ndarray, x_front: float, where: str) -> None:
    """The walker starts on the plain slope: h = 0 for every x up to the front foot's start."""
    ground = Ground(0.0, x, h)
    upto = np.concatenate([x[x <= x_front], [x_front]])
    worst = float(np.max(np.abs(ground.profile(upto))))
    if worst != 0.0:
        raise ParameterError(f"{where}: the walker starts on the plain slope, so h must be 0 up to "
                             f"the front foot's start x = {x_front:.6g} m; it reaches "
                             f"|h| = {worst:.3g} m there (docs/model.md, Uneven ground)")


def front_start_x(config: Config) -> float:
    """The front foot's x at the paper's start (Eq. 22): 2 d cos(phi) sin(alpha / 2) [m]."""
    return 2 * config.d * math.cos(config.walker.phi) * math.sin(math.radians(config.spine.alpha) / 2)


def check_terrain(config: Config) -> None:
    """A terrain file that can be read and that starts on the plain slope (ParameterError
    otherwise, before any work)."""
    path = config.terrain.terrain_file
    if path is None:
        return
    x, h = read_profile(path)
    check_start_on_slope(x, h, front_start_x(config), f"terrain_file {path!r}")


def profile_knots(config: Config, x_reach: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The knots of the ground's profile h (file or random terrain, the latter reaching at least
    ``x_reach``), or None for the plain slope, the step terrain, and a profile of zeros."""
    t = config.terrain
    if t.terrain_file is not None:
        x, h = read_profile(t.terrain_file)
    elif t.terrain == "random" and t.terrain_sigma > 0:
        x0 = front_start_x(config) + t.terrain_start
        x, h = random_knots(t.terrain_sigma, t.terrain_dx, t.terrain_seed, x0, max(x_reach, x0))
    else:
        return None
    if not np.any(h):
        return None
    return x, h


#: Speed [m/s] that a run's terrain is first drawn for: a run that gets farther stops at the end of
#: the knots (the kernel's terrain_end guard) and is run again on a terrain drawn twice as far,
#: the same up to there (prefix-stable draws), so no result depends on it.
REACH_SPEED = 3.0


def reach(config: Config) -> float:
    """How far downhill [m, x] a run's terrain is first drawn: the front foot's start, plus the
    steps it can take (``max_steps_front`` chords, or ``REACH_SPEED`` for ``t_end``), plus the
    walker's size."""
    w, r = config.walker, config.run
    if r.max_steps_front > 0:
        ahead = (r.max_steps_front + 4) * w.step_length
    else:
        ahead = REACH_SPEED * r.t_end
    return front_start_x(config) + config.terrain.terrain_start + ahead + 2 * (w.R + w.L)


def draws_for(config: Config, x_reach: float) -> int:
    """How many step-terrain offsets each wheel is first given for a run reaching ``x_reach``."""
    return int(math.ceil(x_reach / config.walker.step_length)) + 8


@dataclass(frozen=True)
class GroundVector:
    """The ground as the kernel reads it (``_kernel.layout``: P_TERRAIN ... and the arrays)."""

    code: float  # TERRAIN_SLOPE, TERRAIN_PROFILE or TERRAIN_STEPS
    arrays: np.ndarray  # profile: x then h; steps: the rear's offsets then the front's
    n: int  # knots, or draws per wheel
    end: float  # x no hub may pass (inf: none)


def ground_vector(config: Config, scale: int = 1) -> GroundVector:
    """The ground of ``config``'s run, drawn ``scale`` times as far as :func:`reach` says (the
    run is repeated with a larger scale when it reaches the end)."""
    from .. import _kernel as K

    t, w = config.terrain, config.walker
    x_reach = reach(config) * scale
    if t.terrain == "steps":
        if t.terrain_sigma == 0:
            return GroundVector(K.TERRAIN_SLOPE, np.empty(0), 0, math.inf)
        n = draws_for(config, x_reach)
        rear = step_offsets(t.terrain_sigma, t.terrain_seed, REAR_STREAM, n)
        front = step_offsets(t.terrain_sigma, t.terrain_seed, FRONT_STREAM, n)
        return GroundVector(K.TERRAIN_STEPS, np.concatenate([rear, front]), n, math.inf)
    knots = profile_knots(config, x_reach)
    if knots is None:
        return GroundVector(K.TERRAIN_SLOPE, np.empty(0), 0, math.inf)
    x, h = knots
    end = math.inf if t.terrain_file is not None else float(x[-1]) - (w.R + w.L) - t.terrain_dx
    return GroundVector(K.TERRAIN_PROFILE, np.concatenate([x, h]), len(x), end)

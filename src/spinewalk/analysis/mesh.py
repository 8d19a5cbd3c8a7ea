"""The mesh method for the mean first-passage time on the step terrain (docs/model.md,
"Stochastic stability"; Byl and Tedrake 2009, Saglam and Byl 2014).

On the step terrain (``terrain = steps``) the walker is a Markov chain on the front wheel's
touchdowns. Its state right after one: the angles and rates (8), the feet's gap along the slope,
the offsets of the two stance feet's lines and the rear wheel's pending offset (the one its next
forward touchdown meets, drawn at its last one). One front-to-front transition draws the front's
next offset, which decides where the front lands, and at the rear's touchdown in between the
rear's next pending offset, which the transition does not feel (it only enters the next state).
So a mesh point costs one simulated step per front offset; each result branches over the rear's
draws for free. (A rear wheel that lands twice in one front step meets a draw inside the step;
that draw is taken at its mean, 0, and such transitions are counted.)

The draws are quantized: ``levels`` bins of equal width over [-Z_MAX, Z_MAX] standard deviations
(the outer two open to infinity), each drawn as its conditional mean with its probability. The
mesh covers the reachable set only: from the start's first touchdowns, every quantized transition
of every mesh point is simulated, and a result farther than ``radius`` (in scaled coordinates:
each coordinate over its spread in a short Monte Carlo pilot, the offsets over sigma) from every
mesh point becomes a new one; the others go to their nearest (scipy's cKDTree). A transition that
fails goes to the absorbing state.

With Q the transition matrix among the mesh points, the metastable MFPT is 1 / (1 - lambda_2),
lambda_2 the largest eigenvalue of Q (the second of the whole chain, whose first, 1, is the
absorbing state's); and the expected number of front steps from the start, counted as
``n_steps_front`` counts them (the first front touchdown is step 1), is the average of
(I - Q)^-1 1 over the start's first touchdowns, 0 for a start that fails before it: what Monte
Carlo from the start estimates. The mesh's own convergence is the same at ``coarse`` times the
radius.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from .. import _kernel as K
from ..model.geometry import along_slope, rest_state
from ..model.packing import pack, start_vector
from ..model.params import Config, ParameterError

Z_MAX = 3.5  # the quantized draws' inner bins cover [-Z_MAX, Z_MAX] standard deviations
LEVELS = 9
RADIUS = 0.5  # mesh resolution in scaled coordinates
COARSE = 2.0  # the convergence check's radius, as a multiple of RADIUS
MAX_POINTS = 40_000
PILOT_RUNS = 8
PILOT_STEPS = 60
_DRAWS = 3  # offsets per wheel in a transition's model vector (the second and third: 0)


def quantized_normal(levels: int) -> tuple[np.ndarray, np.ndarray]:
    """(values, probabilities) of a standard normal draw quantized into ``levels`` bins of
    equal width over [-Z_MAX, Z_MAX] (the outer two reaching to -inf and +inf): each bin's
    conditional mean and its probability mass (they sum to 1, and the mean is 0)."""
    if levels < 2:
        raise ParameterError(f"the mesh needs at least 2 levels of the draws; got {levels}")
    edges = np.linspace(-Z_MAX, Z_MAX, levels - 1)
    edges = np.concatenate([[-np.inf], edges, [np.inf]])
    mass = np.diff(ndtr(edges))
    pdf = np.exp(-0.5 * np.where(np.isfinite(edges), edges, 0.0) ** 2) / math.sqrt(2 * math.pi)
    pdf[~np.isfinite(edges)] = 0.0
    mean = (pdf[:-1] - pdf[1:]) / mass  # E[z | bin] for the standard normal
    return mean, mass


@dataclass
class Chain:
    """The mesh's Markov chain: its points' exact states and the transitions among them."""

    y: list  # each point's state (layout NY)
    data: list  # ... and its run state (layout D_SIZE)
    coords: list  # ... and its scaled coordinates
    rows: list  # transitions: (from, to, probability); to = -1: the absorbing failure
    double_rear: int = 0  # transitions in which the rear wheel landed twice
    n_steps: int = 0  # simulated steps


class _Mesh:
    """Builds the chain of one walker at one resolution (module docstring)."""

    def __init__(self, config: Config, levels: int, radius: float, scale: np.ndarray,
                 max_points: int, workers: int | None, progress: bool):
        t = config.terrain
        self.config = config
        self.sigma = t.terrain_sigma
        self.z, self.p = quantized_normal(levels)
        self.radius = radius
        self.scale = scale
        self.max_points = max_points
        self.workers = workers
        self.progress = progress
        self.base = pack(config)  # the model vector's fixed part and the ground's code
        self.tan_phi = math.tan(config.walker.phi)
        run = config.run
        self.options = K.Options(float(run.rtol), float(run.atol), float(run.max_step),
                                 float(run.event_tol), float(run.simultaneous),
                                 2_000_000, float(K.CHATTER_S))
        self.t_step = 2 * run.stall_time + 1.0  # a step takes less, or the walker stalled

    # ---- the Markov coordinates ---------------------------------------------------------------

    def coordinates(self, y: np.ndarray, data: np.ndarray) -> np.ndarray:
        """Scaled coordinates of a state at a front touchdown: the 8 angles and rates, the feet's
        gap along the slope, the stance lines' offsets and the rear's pending offset."""
        feet = data[K.D_FEET:K.D_FEET + 4]
        gap = along_slope(feet[2] - feet[0], feet[3] - feet[1], self.config.walker.phi)
        raw = np.concatenate([y[:K.N_MECH], [gap, data[K.D_OFFSET[K.FRONT]],
                                             data[K.D_OFFSET[K.REAR]], data[K.D_NEXT[K.REAR]]]])
        return raw / self.scale

    # ---- transitions ----------------------------------------------------------------------------

    def _model(self, rear_draw: float, front_draw: float) -> np.ndarray:
        """The model vector of one transition: the walker's, with the step terrain's draws that
        this step can meet (the rear's, should it land twice; the front's after its touchdown)."""
        m = np.array(self.base.model[:K.P_SIZE])
        m[K.P_N_GROUND] = _DRAWS
        draws = np.zeros(2 * _DRAWS)
        draws[0] = rear_draw
        draws[_DRAWS] = front_draw
        return np.concatenate([m, draws])

    def steps(self, ys: np.ndarray, datas: np.ndarray, fronts: np.ndarray):
        """One front step from each (ys[i], datas[i]), the front landing on offset fronts[i]
        (run in chunks on the executor's workers). The rear's draws in the step are 0: the
        first one is the next state's pending offset, set by the caller for each draw."""
        models = np.repeat(self._model(0.0, 0.0)[None, :], len(ys), axis=0)
        datas = datas.copy()
        datas[:, K.D_NEXT[K.FRONT]] = fronts
        datas[:, K.D_DRAWS[K.REAR]] = 0.0
        datas[:, K.D_DRAWS[K.FRONT]] = 0.0
        return run_steps(models, datas, ys, self.t_step, self.options, self.workers)


def run_steps(models, datas, ys, t_end, options, workers):
    """:func:`_kernel.run.step_batch` over chunks of the rows on ``workers`` local processes."""
    from ..studies.executors import map_ordered

    n = len(ys)
    n_chunks = max(1, min(n, 4 * (workers or _cores())))
    bounds = np.linspace(0, n, n_chunks + 1).astype(int)
    args = [(models[a:b], datas[a:b], ys[a:b], t_end, tuple(options))
            for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    parts = map_ordered(_step_chunk, args, workers=workers)
    return tuple(np.concatenate([part[k] for part in parts]) for k in range(6))


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def _step_chunk(models, datas, ys, t_end, options):
    """One chunk of transitions (in a worker): outcome, cause, duration, state, run state and the
    rear's touchdowns of each."""
    from .._kernel.interrupt import call_deferring_sigint, redeliver_sigint

    models = np.ascontiguousarray(models)
    models.flags.writeable = False
    res, late = call_deferring_sigint(K.step_batch, models, np.ascontiguousarray(datas),
                                      np.ascontiguousarray(ys), float(t_end), K.Options(*options),
                                      64)
    if res.n_done < len(ys) or late:
        redeliver_sigint()
    return res.outcome, res.cause, res.t_final, res.y, res.data, res.n_rear


# ---- building the chain -------------------------------------------------------------------------


def _pilot_scale(config: Config, seed: int) -> np.ndarray:
    """Each Markov coordinate's spread over the front touchdowns of a few short Monte Carlo runs
    (angles, rates, the gap), sigma for the offsets: the mesh's units."""
    from ..simulate import simulate

    sigma = config.terrain.terrain_sigma
    rows = []
    for i in range(PILOT_RUNS):
        traj = simulate(config.replace(terrain_seed=seed + i, max_steps_front=PILOT_STEPS,
                                       t_end=(PILOT_STEPS + 2) * config.run.stall_time,
                                       output_rate=0.0))
        ev = traj.raw.events
        front = ev[(ev[:, K.EV_WHEEL] == K.FRONT) & (ev[:, K.EV_DIR] == K.FORWARD)]
        for row in front:
            y = row[K.EV_Y_AFTER_COLS]
            f = row[K.EV_FEET_AFTER_COLS]
            rows.append(np.concatenate([y[:K.N_MECH], [along_slope(f[2] - f[0], f[3] - f[1],
                                                                   config.walker.phi)]]))
    if len(rows) < 4:
        raise ParameterError("the mesh's pilot runs fail at once on this terrain: too few front "
                             "touchdowns to scale the mesh (lower terrain_sigma)")
    spread = np.std(np.array(rows), axis=0)
    spread = np.maximum(spread, 1e-3 * np.maximum(np.max(np.abs(np.array(rows)), axis=0), 1e-9))
    return np.concatenate([spread, [sigma, sigma, sigma]])


def _branch(mesh: _Mesh, chain: Chain, tree, y, data, n_rear, weight, source, new_points):
    """The next states of one simulated step (the rear's pending offset over its draws when the
    rear landed), each sent to its nearest mesh point or made a new one; transitions recorded."""
    if n_rear == 0:
        variants = [(data, 1.0)]
    else:
        variants = []
        for zr, pr in zip(mesh.z, mesh.p):
            d = data.copy()
            d[K.D_NEXT[K.REAR]] = mesh.sigma * zr
            variants.append((d, pr))
        if n_rear > 1:
            chain.double_rear += 1
    for d, pr in variants:
        c = mesh.coordinates(y, d)
        j = _nearest(chain, tree, c, mesh.radius)
        if j < 0:
            if len(chain.y) >= mesh.max_points:
                raise ParameterError(f"the mesh reached {mesh.max_points} points before covering "
                                     f"the reachable set: use a larger radius or fewer levels")
            j = len(chain.y)
            chain.y.append(y.copy())
            chain.data.append(d)
            chain.coords.append(c)
            new_points.append(j)
        chain.rows.append((source, j, weight * pr))


def _nearest(chain: Chain, tree, c: np.ndarray, radius: float) -> int:
    """The mesh point within ``radius`` of c (the nearest), or -1: the tree holds the points of
    earlier generations, this generation's new points are searched directly."""
    best, where = np.inf, -1
    if tree is not None:
        dist, idx = tree.query(c)
        best, where = dist, int(idx)
    n_tree = 0 if tree is None else tree.n
    if len(chain.coords) > n_tree:
        recent = np.asarray(chain.coords[n_tree:])
        dist = np.sqrt(((recent - c) ** 2).sum(axis=1))
        k = int(np.argmin(dist))
        if dist[k] < best:
            best, where = dist[k], n_tree + k
    return where if best <= radius else -1


def build_chain(mesh: _Mesh) -> tuple[Chain, list[tuple[int, float]], float]:
    """The chain over the reachable set, the start's distribution over its first touchdowns
    ((point or -1 for a failure, probability)), and the seconds simulated (kernel time)."""
    from scipy.spatial import cKDTree

    chain = Chain([], [], [], [])
    start = rest_state(mesh.config)
    p0 = pack(mesh.config, start)
    y0 = start_vector(mesh.config, start)
    ys, datas, fronts, weights = [], [], [], []
    for zf, pf in zip(mesh.z, mesh.p):
        for zr, pr in zip(mesh.z, mesh.p):
            d = p0.data.copy()
            d[K.D_NEXT[K.REAR]] = mesh.sigma * zr
            ys.append(y0)
            datas.append(d)
            fronts.append(mesh.sigma * zf)
            weights.append(pf * pr)
    t0 = time.perf_counter()
    kernel_s = 0.0
    initial: list[tuple[int, float]] = []
    frontier = _advance(mesh, chain, None, np.array(ys), np.array(datas), np.array(fronts),
                        np.array(weights), [-1] * len(ys), initial)
    kernel_s += time.perf_counter() - t0
    while frontier:
        tree = cKDTree(np.asarray(chain.coords))
        ys = np.repeat(np.asarray([chain.y[i] for i in frontier]), len(mesh.z), axis=0)
        datas = np.repeat(np.asarray([chain.data[i] for i in frontier]), len(mesh.z), axis=0)
        fronts = np.tile(mesh.sigma * mesh.z, len(frontier))
        weights = np.tile(mesh.p, len(frontier))
        sources = np.repeat(frontier, len(mesh.z)).tolist()
        t0 = time.perf_counter()
        frontier = _advance(mesh, chain, tree, ys, datas, fronts, weights, sources, None)
        kernel_s += time.perf_counter() - t0
        if mesh.progress:
            _say(f"mesh: {len(chain.y)} points, {len(frontier)} new")
    return chain, initial, kernel_s


def _advance(mesh, chain, tree, ys, datas, fronts, weights, sources, initial):
    """Simulate one step from each row and branch the results (:func:`_branch`); the start's
    rows (``initial`` a list) record their first touchdowns there. Returns the new points."""
    outcome, cause, t_final, y_out, data_out, n_rear = mesh.steps(ys, datas, fronts)
    chain.n_steps += len(ys)
    new_points: list[int] = []
    for i in range(len(ys)):
        stepped = outcome[i] == K.WALKING and cause[i] == K.EndCause.FRONT_STEPS
        if not stepped:
            if initial is not None:
                initial.append((-1, float(weights[i])))
            else:
                chain.rows.append((sources[i], -1, float(weights[i])))
            continue
        if initial is not None:
            before = len(chain.rows)
            _branch(mesh, chain, tree, y_out[i], data_out[i], int(n_rear[i]), float(weights[i]),
                    -2, new_points)
            for _, j, w in chain.rows[before:]:
                initial.append((j, w))
            del chain.rows[before:]
        else:
            _branch(mesh, chain, tree, y_out[i], data_out[i], int(n_rear[i]), float(weights[i]),
                    sources[i], new_points)
    return new_points


def _say(text: str) -> None:
    import sys

    print(text, file=sys.stderr, flush=True)


# ---- solving it -----------------------------------------------------------------------------------


def solve(chain: Chain, initial: list[tuple[int, float]]) -> dict[str, float]:
    """lambda_2 (the largest eigenvalue of the transient block Q), the metastable MFPT
    1 / (1 - lambda_2), and the expected front steps from the start (module docstring)."""
    from scipy.sparse import csr_matrix, identity
    from scipy.sparse.linalg import eigs, spsolve

    n = len(chain.y)
    if n == 0:
        return {"lambda2": 0.0, "mfpt_stationary": 1.0, "mfpt_steps": 0.0}
    rows = np.array([r for r, j, _ in chain.rows if j >= 0], dtype=int)
    cols = np.array([j for r, j, _ in chain.rows if j >= 0], dtype=int)
    vals = np.array([w for r, j, w in chain.rows if j >= 0])
    Q = csr_matrix((vals, (rows, cols)), shape=(n, n))
    if n > 2:
        lam = eigs(Q, k=1, which="LM", return_eigenvectors=False, tol=1e-12, maxiter=20 * n)
        lam2 = float(np.max(np.abs(lam)))
    else:
        lam2 = float(np.max(np.abs(np.linalg.eigvals(Q.toarray()))))
    visits = spsolve((identity(n, format="csc") - Q.tocsc()), np.ones(n))
    steps = sum(w * (visits[j] if j >= 0 else 0.0) for j, w in initial)
    stationary = math.inf if lam2 >= 1.0 else 1.0 / (1.0 - lam2)
    return {"lambda2": lam2, "mfpt_stationary": stationary, "mfpt_steps": float(steps)}


def mesh_mfpt(config: Config, *, seed: int = 0, workers: int | None = None,
              progress: bool = False, levels: int = LEVELS, radius: float = RADIUS,
              coarse: float = COARSE, max_points: int = MAX_POINTS):
    """The mesh method's MFPT of ``config``'s walker on its step terrain, at ``radius`` and at
    ``coarse`` times it (an ``analysis.mfpt.MfptResult`` whose ``mesh`` holds the numbers)."""
    from .mfpt import MfptResult

    t = config.terrain
    if t.terrain != "steps" or t.terrain_sigma <= 0:
        raise ParameterError("the mesh method needs the step terrain: terrain = steps and "
                             "terrain_sigma > 0 (docs/model.md, Stochastic stability)")
    if not radius > 0 or not coarse > 1:
        raise ParameterError(f"the mesh needs radius > 0 and coarse > 1; got {radius}, {coarse}")
    scale = _pilot_scale(config, seed)
    out = {}
    kernel_s = 0.0
    for name, r in (("fine", radius), ("coarse", coarse * radius)):
        mesh = _Mesh(config, levels, r, scale, max_points, workers, progress)
        chain, initial, seconds = build_chain(mesh)
        kernel_s += seconds
        out[name] = {**solve(chain, initial), "mesh_points": len(chain.y), "radius": r,
                     "steps_simulated": chain.n_steps, "double_rear_steps": chain.double_rear}
    fine, coarse_ = out["fine"], out["coarse"]
    numbers = {"mfpt_steps": fine["mfpt_steps"], "mfpt_stationary": fine["mfpt_stationary"],
               "lambda2": fine["lambda2"], "mesh_points": fine["mesh_points"],
               "radius": radius, "levels": levels,
               "mfpt_steps_coarse": coarse_["mfpt_steps"],
               "mfpt_stationary_coarse": coarse_["mfpt_stationary"],
               "mesh_points_coarse": coarse_["mesh_points"], "radius_coarse": coarse_["radius"],
               "steps_simulated": fine["steps_simulated"] + coarse_["steps_simulated"],
               "double_rear_steps": fine["double_rear_steps"]}
    return MfptResult("mesh", None, kernel_s=kernel_s, mesh=numbers)

"""The mesh method for the mean first-passage time on the step terrain (docs/model.md,
"Stochastic stability"; Byl and Tedrake 2009, Saglam and Byl 2014).

On the step terrain (``terrain = steps``) the walker is a Markov chain on the front wheel's
touchdowns. Its state right after one: the angles and rates (8), the feet's gap along the slope,
the time since the rear's last forward touchdown (its stall clock), the offsets of the two stance
feet's lines and the rear wheel's pending offset (the one its next forward touchdown meets, drawn
at its last one). One front-to-front transition draws the front's
next offset, which decides where the front lands, and at the rear's touchdown in between the
rear's next pending offset, which the step does not feel (it only enters the next state). So a
mesh point costs one simulated step per front offset, and each result branches over the rear's
draws for free. A rear wheel that lands twice in one front step meets a draw inside the step:
such a step is simulated again for each level of that draw. (A third rear touchdown in one front
step meets the draw's mean, 0; such steps are counted.)

The draws are quantized: ``levels`` bins of equal width over [-Z_MAX, Z_MAX] standard deviations
(the outer two open to infinity), each drawn as its conditional mean with its probability.

The mesh covers the reachable set only. The three offsets take the quantized values only, and
are kept exactly: states with different offsets are never merged. The other coordinates are cut
into the cells of a regular grid of side ``cell`` in scaled coordinates (each over its spread in
a short Monte Carlo pilot). A mesh point is a cell (with its three offsets) that some transition
reached, represented by the exact state that reached it first. From the start's first touchdowns, every
quantized transition of every mesh point is simulated, generation by generation, and each
result goes to its cell's point (a new point if the cell is new), until no new cell turns up. A
transition that fails goes to the absorbing state.

With Q the transition matrix among the mesh points, the metastable MFPT is 1 / (1 - lambda_2),
lambda_2 the largest eigenvalue of Q (the second of the whole chain, whose first, 1, is the
absorbing state's); and the expected number of front steps from the start, counted as
``n_steps_front`` counts them (the first front touchdown is step 1), is the average of
(I - Q)^-1 1 over the start's first touchdowns, 0 for a start that fails before it: what Monte
Carlo from the start estimates. The mesh's own convergence is the same numbers at ``coarse``
times the cell.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr

from .. import _kernel as K
from ..model.geometry import along_slope, rest_state
from ..model.packing import pack, start_vector
from ..model.params import Config, ParameterError

Z_MAX = 3.5  # the quantized draws' inner bins cover [-Z_MAX, Z_MAX] standard deviations
LEVELS = 7
CELL = 1.0  # the grid's side in scaled coordinates
COARSE = 2.0  # the convergence check's cell, as a multiple of CELL
MAX_POINTS = 400_000
PILOT_RUNS = 8
PILOT_STEPS = 60
_DRAWS = 3  # offsets per wheel in a transition's model vector (all 0: see _Mesh.steps)
_CHUNK = 512  # transitions per task on the workers


def quantized_normal(levels: int) -> tuple[np.ndarray, np.ndarray]:
    """(values, probabilities) of a standard normal draw quantized into ``levels`` bins of
    equal width over [-Z_MAX, Z_MAX] (the outer two reaching to -inf and +inf): each bin's
    conditional mean, scaled so that the values keep the draw's variance 1 (conditional means
    alone lose the spread within each bin: at 7 levels a quarter of it, and the walker then
    meets smoother ground than the one it is meant to), and its probability mass. The masses
    sum to 1 and the mean is 0."""
    if not isinstance(levels, int) or isinstance(levels, bool) or levels < 2:
        raise ParameterError(f"the mesh needs at least 2 levels of the draws; got {levels!r}")
    inner = np.linspace(-Z_MAX, Z_MAX, levels - 1) if levels > 2 else np.zeros(1)  # 2: halves
    edges = np.concatenate([[-np.inf], inner, [np.inf]])
    mass = np.diff(ndtr(edges))
    finite = np.isfinite(edges)
    pdf = np.where(finite, np.exp(-0.5 * np.where(finite, edges, 0.0) ** 2), 0.0)
    pdf /= math.sqrt(2 * math.pi)
    mean = (pdf[:-1] - pdf[1:]) / mass  # E[z | bin] for the standard normal
    return mean / math.sqrt(float(np.sum(mass * mean ** 2))), mass


@dataclass
class Chain:
    """The mesh's Markov chain: the transitions among its points, where the start's first
    touchdowns land, and what building it took."""

    points: int = 0
    rows: list = field(default_factory=list)  # (from, to, probability) arrays; to >= 0
    initial: tuple = ()  # (to, probability) arrays of the start's first touchdowns
    generations: int = 0
    steps_simulated: int = 0
    double_rear: int = 0  # front steps in which the rear wheel landed twice (branched)
    triple_rear: int = 0  # ... three times or more (its third offset 0)
    kernel_s: float = 0.0  # seconds the transitions took (on the workers, summed)

    def matrix(self):
        """Q, the transient block (scipy CSR; duplicates summed)."""
        from scipy.sparse import csr_matrix

        frm, to, p = (np.concatenate([r[k] for r in self.rows]) if self.rows else np.empty(0)
                      for k in range(3))
        return csr_matrix((p, (frm.astype(np.int64), to.astype(np.int64))),
                          shape=(self.points, self.points))


class _Mesh:
    """One walker's chain at one cell size (module docstring)."""

    def __init__(self, config: Config, levels: int, cell: float, scale: np.ndarray,
                 max_points: int):
        self.config = config
        self.sigma = config.terrain.terrain_sigma
        self.phi = config.walker.phi
        self.z, self.p = quantized_normal(levels)
        self.cell = cell
        self.scale = scale
        self.max_points = max_points
        self.cells: dict[bytes, int] = {}
        self.model = transition_model(config)
        run = config.run
        self.options = (float(run.rtol), float(run.atol), float(run.max_step),
                        float(run.event_tol), float(run.simultaneous), 2_000_000,
                        float(K.CHATTER_S))
        self.t_step = 2 * run.stall_time + 1.0  # a step takes less, or the walker stalled

    def coordinates(self, y: np.ndarray, data: np.ndarray) -> np.ndarray:
        """Scaled coordinates of states at a front touchdown (rows): :func:`markov_coordinates`
        over the mesh's units."""
        return markov_coordinates(y, data, self.phi) / self.scale

    def assign(self, y: np.ndarray, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each state's mesh point (its cell's), and the rows that made new points."""
        c = self.coordinates(y, data)
        n = N_CONTINUOUS
        keys = np.column_stack([np.floor(c[:, :n] / self.cell),
                                np.round(c[:, n:] * 1e6)]).astype(np.int64)
        keys = np.ascontiguousarray(keys).view(np.dtype((np.void, 8 * keys.shape[1]))).ravel()
        unique, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        ids = np.empty(len(unique), dtype=np.int64)
        new_rows = []
        for u, (key, row) in enumerate(zip(unique.tolist(), first.tolist())):
            j = self.cells.get(key)
            if j is None:
                j = self.cells[key] = len(self.cells)
                new_rows.append(row)
            ids[u] = j
        if len(self.cells) > self.max_points:
            raise ParameterError(f"the mesh grew past {self.max_points} points before covering "
                                 f"the reachable set: use a larger cell or fewer levels")
        return ids[inverse.ravel()], np.asarray(new_rows, dtype=np.int64)

    def branches(self, y, data, n_rear, weight, source):
        """The next states of simulated steps that ended at a front touchdown: over the rear's
        draws where the rear landed (its pending offset is then new), as they are where not."""
        landed = np.flatnonzero(n_rear > 0)
        kept = np.flatnonzero(n_rear == 0)
        L = len(self.z)
        ys = np.concatenate([np.repeat(y[landed], L, axis=0), y[kept]])
        datas = np.concatenate([np.repeat(data[landed], L, axis=0), data[kept]])
        datas[:len(landed) * L, K.D_NEXT[K.REAR]] = np.tile(self.sigma * self.z, len(landed))
        weights = np.concatenate([np.repeat(weight[landed], L) * np.tile(self.p, len(landed)),
                                  weight[kept]])
        sources = np.concatenate([np.repeat(source[landed], L), source[kept]])
        return ys, datas, weights, sources


#: The Markov coordinates gridded in cells (the angles and rates, the gap, the rear's clock); the
#: three offsets after them are kept exactly.
N_CONTINUOUS = 10


def markov_coordinates(y: np.ndarray, data: np.ndarray, phi: float) -> np.ndarray:
    """The Markov state at front touchdowns (rows), unscaled: angles and rates, the feet's gap
    along the slope [m], the time since the rear's last forward touchdown [s] (the run state's
    D_LAST_STEP, kept relative to the touchdown), the front and rear stance lines' offsets and
    the rear's pending one [m]."""
    feet = data[:, K.D_FEET:K.D_FEET + 4]
    gap = along_slope(feet[:, 2] - feet[:, 0], feet[:, 3] - feet[:, 1], phi)
    return np.column_stack([y[:, :K.N_MECH], gap, -data[:, K.D_LAST_STEP + K.REAR],
                            data[:, K.D_OFFSET[K.FRONT]], data[:, K.D_OFFSET[K.REAR]],
                            data[:, K.D_NEXT[K.REAR]]])


def transition_model(config: Config) -> np.ndarray:
    """The model vector of one transition: the walker's, with a step terrain of ``_DRAWS``
    offsets per wheel, all 0. The draws a step meets are set in its run state instead (the
    front's in D_NEXT); the rear's after its touchdown is the next state's, set per branch."""
    base = pack(config)
    m = np.array(base.model[:K.P_SIZE])
    m[K.P_N_GROUND] = _DRAWS
    return np.concatenate([m, np.zeros(2 * _DRAWS)])


def _step_chunk(model, rear_draws, datas, ys, t_end, options):
    """One chunk of transitions (in a worker): outcome, cause, state, run state (the rear's last
    step relative to the new touchdown) and the rear's touchdowns of each, the seconds they
    took, and each step's duration."""
    from .._kernel.interrupt import call_deferring_sigint, redeliver_sigint

    models = np.repeat(np.asarray(model)[None, :], len(ys), axis=0)
    models[:, K.P_GROUND] = rear_draws  # the offset a second rear touchdown meets
    models.flags.writeable = False
    t0 = time.perf_counter()
    res, late = call_deferring_sigint(K.step_batch, models, np.ascontiguousarray(datas),
                                      np.ascontiguousarray(ys), float(t_end), K.Options(*options),
                                      64)
    seconds = time.perf_counter() - t0
    if res.n_done < len(ys) or late:
        redeliver_sigint()
    data = res.data
    data[:, K.D_LAST_STEP + K.REAR] -= res.t_final
    return res.outcome, res.cause, res.y, data, res.n_rear, seconds, res.t_final


def front_steps(config: Config, ys: np.ndarray, datas: np.ndarray, fronts: np.ndarray,
                rear_draws: np.ndarray | None = None):
    """One front step of ``config``'s walker on the step terrain from each state ``ys[i]`` with
    run state ``datas[i]`` (at a front touchdown, t = 0), its front landing on the line at
    offset ``fronts[i]`` [m] and a second rear touchdown on ``rear_draws[i]`` (default 0), in
    this process: (outcome, cause, t_final, y, data, n_rear) arrays, a row per start, the data's
    rear last step relative to the new touchdown. For the mesh and the gait sensitivity (whose
    walker may be driven by the phase controller, clocked by the front's touchdowns)."""
    if config.terrain.terrain != "steps":
        raise ParameterError("front_steps needs the step terrain (terrain = steps)")
    run = config.run
    options = (float(run.rtol), float(run.atol), float(run.max_step), float(run.event_tol),
               float(run.simultaneous), 2_000_000, float(K.CHATTER_S))
    datas = np.array(datas, dtype=float)
    datas[:, K.D_NEXT[K.FRONT]] = fronts
    datas[:, K.D_DRAWS[K.REAR]] = 0.0
    datas[:, K.D_DRAWS[K.FRONT]] = 0.0
    draws = np.zeros(len(ys)) if rear_draws is None else np.asarray(rear_draws, dtype=float)
    res = _step_chunk(transition_model(config), draws, datas, np.asarray(ys, dtype=float),
                      2 * run.stall_time + 1.0, options)
    return res[0], res[1], res[6], res[2], res[3], res[4]


def _simulate(mesh: _Mesh, executor, ys, datas, fronts, rear_draws, chain: Chain):
    """One front step from each (ys[i], datas[i]), the front landing on offset fronts[i] and a
    second rear touchdown on rear_draws[i], in chunks on the executor; the rear's next draw after
    its (last) touchdown is 0 (the caller branches it)."""
    from ..studies.executors import Task

    datas = datas.copy()
    datas[:, K.D_NEXT[K.FRONT]] = fronts
    datas[:, K.D_DRAWS[K.REAR]] = 0.0
    datas[:, K.D_DRAWS[K.FRONT]] = 0.0
    bounds = list(range(0, len(ys), _CHUNK)) + [len(ys)]
    tasks = [Task(i, (mesh.model, rear_draws[a:b], datas[a:b], ys[a:b], mesh.t_step,
                      mesh.options))
             for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:]))]
    parts: list = [None] * len(tasks)

    def keep(task, result):
        parts[task.key] = result

    executor.map_blocks(_step_chunk, tasks, keep)
    out = [np.concatenate([part[k] for part in parts]) for k in range(5)]
    chain.kernel_s += sum(part[5] for part in parts)
    chain.steps_simulated += len(ys)
    return out


def _advance(mesh, chain, executor, ys, datas, fronts, weights, sources):
    """Simulate one step from each row (again, over the draw a second rear touchdown meets, for
    the rows where the rear landed twice), send its results to their mesh points, record the
    transitions (source -1: the start's) and return the new points' states."""
    L = len(mesh.z)
    res = _simulate(mesh, executor, ys, datas, fronts, np.zeros(len(ys)), chain)
    twice = np.flatnonzero(res[4] >= 2)
    if len(twice):
        chain.double_rear += len(twice)
        again = np.repeat(twice, L)
        res2 = _simulate(mesh, executor, ys[again], datas[again], fronts[again],
                         np.tile(mesh.sigma * mesh.z, len(twice)), chain)
        once = np.flatnonzero(res[4] < 2)
        res = [np.concatenate([a[once], b]) for a, b in zip(res, res2)]
        weights = np.concatenate([weights[once], weights[again] * np.tile(mesh.p, len(twice))])
        sources = np.concatenate([sources[once], sources[again]])
    outcome, cause, y_out, data_out, n_rear = res
    stepped = (outcome == K.WALKING) & (cause == K.EndCause.FRONT_STEPS.value)
    chain.triple_rear += int(np.sum(n_rear[stepped] > 2))
    s = np.flatnonzero(stepped)
    yb, db, wb, sb = mesh.branches(y_out[s], data_out[s], n_rear[s], weights[s], sources[s])
    to, new = mesh.assign(yb, db)
    chain.points = len(mesh.cells)
    start = sb < 0
    if np.any(start):
        chain.initial = (to[start], wb[start])
    if np.any(~start):
        chain.rows.append((sb[~start], to[~start], wb[~start]))
    return yb[new], db[new]


def build_chain(mesh: _Mesh, executor, progress=None) -> Chain:
    """The chain over the reachable set (module docstring)."""
    chain = Chain()
    start = rest_state(mesh.config)
    d0 = np.array(pack(mesh.config, start).data)
    d0[K.D_LAST_STEP + K.REAR] = 0.0  # the rear's stall clock starts with the run
    y0 = start_vector(mesh.config, start)
    L = len(mesh.z)
    ys = np.repeat(y0[None, :], L * L, axis=0)
    datas = np.repeat(np.asarray(d0)[None, :], L * L, axis=0)
    datas[:, K.D_NEXT[K.REAR]] = np.tile(mesh.sigma * mesh.z, L)  # the rear's first offset
    fronts = np.repeat(mesh.sigma * mesh.z, L)  # ... and the front's
    weights = np.repeat(mesh.p, L) * np.tile(mesh.p, L)
    first_id = 0
    y_new, d_new = _advance(mesh, chain, executor, ys, datas, fronts, weights,
                            np.full(L * L, -1, dtype=np.int64))
    while len(y_new):
        ids = np.arange(first_id, first_id + len(y_new))
        first_id += len(y_new)
        chain.generations += 1
        if progress is not None:
            progress(chain)
        y_new, d_new = _advance(mesh, chain, executor, np.repeat(y_new, L, axis=0),
                                np.repeat(d_new, L, axis=0), np.tile(mesh.sigma * mesh.z, len(ids)),
                                np.tile(mesh.p, len(ids)), np.repeat(ids, L))
    return chain


# ---- solving it -----------------------------------------------------------------------------------


def solve(chain: Chain) -> dict[str, float]:
    """lambda_2 (the largest eigenvalue of the transient block Q), the metastable MFPT
    1 / (1 - lambda_2), and the expected front steps from the start (module docstring)."""
    n = chain.points
    if n == 0:  # every start fails before its first front touchdown
        return {"lambda2": 0.0, "mfpt_stationary": 1.0, "mfpt_steps": 0.0}
    Q = chain.matrix()
    lam2 = _perron(Q)
    visits = expected_visits(Q)
    to, p = chain.initial if chain.initial else (np.empty(0, dtype=int), np.empty(0))
    steps = float(np.sum(p * visits[to]))
    stationary = math.inf if lam2 >= 1.0 else 1.0 / (1.0 - lam2)
    return {"lambda2": lam2, "mfpt_stationary": stationary, "mfpt_steps": steps}


def _perron(Q) -> float:
    """The largest eigenvalue of the nonnegative Q (real, its spectral radius: Perron-Frobenius),
    by ARPACK; dense for small chains."""
    from scipy.sparse.linalg import eigs

    n = Q.shape[0]
    if n <= 64:
        return float(np.max(np.abs(np.linalg.eigvals(Q.toarray()))))
    lam = eigs(Q, k=1, which="LM", return_eigenvectors=False, tol=1e-12, ncv=min(n - 1, 40),
               maxiter=100 * n)
    return float(np.max(np.abs(lam)))


def expected_visits(Q, rtol: float = 1e-12) -> np.ndarray:
    """(I - Q)^-1 1: the expected visits to transient states before absorption, from each.
    Direct (SuperLU) for small chains; for large ones GMRES with an incomplete-LU
    preconditioner (I - Q is an M-matrix, which ILU handles well), checked by its residual."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import LinearOperator, gmres, spilu, spsolve

    n = Q.shape[0]
    A = (identity(n, format="csc") - Q.tocsc()).tocsc()
    b = np.ones(n)
    if n <= 4000:
        return np.asarray(spsolve(A, b))
    ilu = spilu(A, drop_tol=1e-7, fill_factor=20)
    M = LinearOperator((n, n), ilu.solve)
    x, info = gmres(A, b, x0=ilu.solve(b), M=M, rtol=rtol, atol=0.0, restart=100,
                    maxiter=200)
    residual = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))
    if info != 0 and residual > 1e3 * rtol:
        raise RuntimeError(f"the mesh's visits did not converge (GMRES: {info}, relative "
                           f"residual {residual:.2e})")
    return x


def _pilot_scale(config: Config, seed: int) -> np.ndarray:
    """Each Markov coordinate's spread over the front touchdowns of a few short Monte Carlo runs
    (angles, rates, the gap, the rear's stall clock), sigma for the offsets: the mesh's units."""
    from ..simulate import simulate

    rows = []
    for i in range(PILOT_RUNS):
        traj = simulate(config.replace(terrain_seed=seed + i, max_steps_front=PILOT_STEPS,
                                       t_end=(PILOT_STEPS + 2) * config.run.stall_time + 1.0,
                                       output_rate=0.0))
        last_rear = 0.0
        for row in traj.raw.events:
            if row[K.EV_DIR] != K.FORWARD:
                continue
            if row[K.EV_WHEEL] == K.REAR:
                last_rear = row[K.EV_T]
                continue
            y = row[K.EV_Y_AFTER_COLS]
            f = row[K.EV_FEET_AFTER_COLS]
            gap = along_slope(f[2] - f[0], f[3] - f[1], config.walker.phi)
            rows.append(np.concatenate([y[:K.N_MECH], [gap, row[K.EV_T] - last_rear]]))
    if len(rows) < 4:
        raise ParameterError("the mesh's pilot runs fail at once on this terrain: too few front "
                             "touchdowns to scale the mesh (lower terrain_sigma)")
    rows = np.array(rows)
    spread = np.std(rows, axis=0)
    spread = np.maximum(spread, 1e-3 * np.maximum(np.max(np.abs(rows), axis=0), 1e-9))
    sigma = config.terrain.terrain_sigma
    return np.concatenate([spread, [sigma, sigma, sigma]])


def check_mesh_config(config: Config) -> None:
    t = config.terrain
    if t.terrain != "steps" or not t.terrain_sigma > 0:
        raise ParameterError("the mesh method needs the step terrain: terrain = steps and "
                             "terrain_sigma > 0 (docs/model.md, Stochastic stability)")
    if config.actuation.driven:
        raise ParameterError("the mesh method needs a passive spine: a driven spine's strokes "
                             "depend on time, which the touchdown state does not hold")


def mesh_mfpt(config: Config, *, seed: int = 0, workers: int | None = None,
              progress: bool = False, levels: int = LEVELS, cell: float = CELL,
              coarse: float = COARSE, max_points: int = MAX_POINTS):
    """The mesh method's MFPT of ``config``'s walker on its step terrain, with grid cells of
    side ``cell`` and ``coarse`` times that (an ``analysis.mfpt.MfptResult`` whose ``mesh`` holds
    the numbers); ``seed``: the pilot runs' first terrain_seed."""
    from ..studies.executors import choose_executor
    from .mfpt import MfptResult

    check_mesh_config(config)
    if not (isinstance(cell, (int, float)) and cell > 0 and isinstance(coarse, (int, float))
            and coarse > 1):
        raise ParameterError(f"the mesh needs cell > 0 and coarse > 1; got {cell}, {coarse}")
    scale = _pilot_scale(config, seed)
    report = _reporter() if progress else None
    out = {}
    with choose_executor(workers or _cores(), None, None) as executor:
        for name, side in (("coarse", coarse * cell), ("fine", cell)):
            t0 = time.perf_counter()
            chain = build_chain(_Mesh(config, levels, side, scale, max_points), executor, report)
            out[name] = {**solve(chain), "mesh_points": chain.points, "cell": side,
                         "generations": chain.generations,
                         "steps_simulated": chain.steps_simulated,
                         "double_rear_steps": chain.double_rear,
                         "triple_rear_steps": chain.triple_rear, "kernel_s": chain.kernel_s,
                         "build_s": time.perf_counter() - t0}
    fine, rough = out["fine"], out["coarse"]
    numbers = {"mfpt_steps": fine["mfpt_steps"], "mfpt_stationary": fine["mfpt_stationary"],
               "lambda2": fine["lambda2"], "mesh_points": fine["mesh_points"], "cell": cell,
               "levels": levels, "mfpt_steps_coarse": rough["mfpt_steps"],
               "mfpt_stationary_coarse": rough["mfpt_stationary"],
               "lambda2_coarse": rough["lambda2"], "mesh_points_coarse": rough["mesh_points"],
               "cell_coarse": rough["cell"], "steps_simulated": fine["steps_simulated"]
               + rough["steps_simulated"], "double_rear_steps": fine["double_rear_steps"],
               "triple_rear_steps": fine["triple_rear_steps"],
               "build_s": fine["build_s"], "build_s_coarse": rough["build_s"]}
    return MfptResult("mesh", None, kernel_s=fine["kernel_s"] + rough["kernel_s"], mesh=numbers)


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def _reporter():
    import sys

    def report(chain: Chain) -> None:
        print(f"mesh: generation {chain.generations}, {chain.points} points", file=sys.stderr,
              flush=True)

    return report

"""The mesh method for the mean first-passage time on the step terrain (docs/model.md,
"Stochastic stability"; Byl and Tedrake 2009, Saglam and Byl 2014).

On the step terrain (``terrain = steps``) the walker is a Markov chain on the front wheel's
touchdowns. Its state right after one: the angles and rates (8), the feet's gap along the slope,
the time since the rear's last forward touchdown (its stall clock), the offsets of the two stance
feet's lines, the rear wheel's pending offset (the one its next forward touchdown meets, drawn
at its last one) and the offsets of the lines each wheel's previous foot stood on (a backward
touchdown meets them). One front-to-front transition draws the front's next offset, which decides
where the front lands, and at each rear touchdown in between the rear's next offset. That one
steers the rest of the step (the rear's next leg must not have met its line by the front's
touchdown), so it is drawn inside the step, never set afterwards: a mesh point costs a simulated
step for each level of the front's offset, again for each level of the rear's draw where the rear
landed, and where it landed twice, for each level of the second draw. (A third rear touchdown in
one front step meets the draw's mean, 0; such steps are counted.)

The draws are quantized: ``levels`` bins of equal width over [-Z_MAX, Z_MAX] standard deviations
(the outer two open to infinity), each drawn as its conditional mean, rescaled to keep the
variance, with its probability.

The mesh covers the reachable set only, as Saglam and Byl build it. Its first points are the
states at the front touchdowns of ``samples`` steps of walkers on the real (unquantized) step
terrain, restarted at the start when they fail, about STEPS_PER_WALKER steps each: they are dense
where the chain spends its time. Every quantized transition of every point is simulated, and a
result goes to its nearest point (scipy's cKDTree). With a finite ``radius``, a result farther
than it from every point becomes a new point whose transitions are simulated in turn, until no
result is that far (Saglam and Byl's rule; on this walker's 13 coordinates it grows the mesh by
tens of thousands of points per generation, so the default, infinite, keeps the sampled points
only). A transition that fails goes to the absorbing state.

Distances. In 13 coordinates a few thousand points are far apart, and a plain nearest point is
biased: a result in a sparse, dangerous region goes to a more typical point nearby, the chain
forgets how close to failure it was, and the MFPT comes out long (1.5 to 1.7 times Monte Carlo's
on the default walker at sigma = 0.05). Two things remove most of that bias. Each coordinate is
scaled by its spread among the samples (the offsets by sigma), then weighed by what a difference
in it still changes over the next MEMORY steps (the metric T, with T^T T = sum_k (A^k)^T A^k, A
the least-squares linear map of the mean next state on the state, fitted to the samples' own
transitions): a difference the walker forgets in one step costs little. And a 14th coordinate
carries the risk: the log-odds of failing on the next step, predicted by a least-squares quadratic
fitted to the samples' exact one-step failure probabilities (the transitions give them), weighted
by RISK_WEIGHT; so a result goes to a point about as likely to fail next as itself. On the
default walker at sigma = 0.03 the singular values of T are 1, 0.07, 0.03, 0.02 and smaller; its
strongest direction is nearly the hubs' distance, which the spine holds: the samples hardly
differ in it (their variance along it is 1.4e-5 of the largest; least squares on two halves of
them gives the same gain), but a difference in it returns some 30-fold in the next state.
Between states that occur, the weaker directions count as much or more. The previous
feet's lines, part of the state (a backward touchdown meets them), are not coordinates: each
point's steps start from its own, and with them as two more coordinates the mesh moved away from
Monte Carlo (at sigma = 0.02, sampling seeds 0, 1, 2: 1254, 920, 1582 steps against 2098, 2541,
2182 without, Monte Carlo 2087, 1795 .. 2441).

The leg phase (:func:`leg_phase`: the feet's gap modulo the leg spacing) is neutral in the return
map, and on rough ground it wanders like a random walk by a few millimetres a step, while the
chance of failing depends on it. The sampled points hold the phases near the start's only, and
the chain cannot wander beyond its points as the walker does: where the walker lives long
enough to wander further (sigma 0.015 and below on the default walker), the chain misses the
failures. Nor does the chain carry the phase it has: a result's nearest point is picked by the
other coordinates, and its phase differs from the result's by several times the walker's step.
``phase_empty_m`` reports the longest arc of the phase without a point; ``phase_step_m``,
``phase_snap_m`` and ``phase_wander_m`` how far the walker's step, the snapping to the nearest
point and the chain over PHASE_LAG steps move it (docs/mesh.md).

With Q the transition matrix among the mesh points, the metastable MFPT is 1 / (1 - lambda_2),
lambda_2 the largest eigenvalue of Q (the second of the whole chain, whose first, 1, is the
absorbing state's); and the expected number of front steps from the start, counted as
``n_steps_front`` counts them (the first front touchdown is step 1), is the average of
(I - Q)^-1 1 over the start's first touchdowns, 0 for a start that fails before it: what Monte
Carlo from the start estimates. The mesh's own convergence is the same numbers from a quarter of
the samples.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr

from .. import _kernel as K
from ..model.geometry import along_slope, rest_state
from ..model.packing import pack, start_vector, with_ground
from ..model.params import Config, ParameterError
from .mfpt_stats import MfptResult, tolerances

Z_MAX = 3.5  # the quantized draws' inner bins cover [-Z_MAX, Z_MAX] standard deviations
LEVELS = 7
MIN_LEVELS = 5
SAMPLES = 2_000  # sampled front touchdowns: the mesh's first points
RADIUS = math.inf  # a result farther than this from every point (scaled units) becomes a new one
COARSE = 4  # the convergence check uses SAMPLES / COARSE samples
STEPS_PER_WALKER = 50  # sampled front touchdowns per walker (walkers = samples / this)
MIN_WALKERS = 10
MEMORY = 5  # front steps of the linear map over which a snapping error is weighed (the metric)
RISK_WEIGHT = 3.0  # the risk coordinate's weight against the metric's strongest direction
RISK_FLOOR = 1e-4  # one-step failure probabilities are clipped to [floor, 1 - floor] for the fit
MAX_POINTS = 400_000
LEAK = 1e-12  # a row summing to less than 1 - LEAK leaks to failure (fails_surely)
N_MARKOV = 13  # coordinates of the distance (markov_coordinates)
N_LINES = 3  # its last ones: the lines' offsets [m], scaled by sigma
GAP = K.N_MECH  # its column of the feet's gap along the slope (after the angles and rates)
_DRAWS = 3  # offsets per wheel in a transition's model vector (all 0: see _Mesh.steps)
_CHUNK = 512  # transitions per task on the workers
STEP_BUDGET = 2_000_000  # integrator steps a transition may take (beyond: a solver failure)


def quantized_normal(levels: int) -> tuple[np.ndarray, np.ndarray]:
    """(values, probabilities) of a standard normal draw quantized into ``levels`` bins of
    equal width over [-Z_MAX, Z_MAX] (the outer two reaching to -inf and +inf): each bin's
    conditional mean, scaled so that the values keep the draw's variance 1 (conditional means
    alone lose the spread within each bin: at 7 levels a quarter of it, and the walker then
    meets smoother ground than the one it is meant to), and its probability mass. The masses
    sum to 1 and the mean is 0."""
    if not isinstance(levels, int) or isinstance(levels, bool) or levels < MIN_LEVELS:
        raise ParameterError(f"the mesh needs at least {MIN_LEVELS} levels of the draws; got "
                             f"{levels!r} (fewer bins either lose the draws' spread or keep it "
                             f"by rare, huge steps)")
    edges = np.concatenate([[-np.inf], np.linspace(-Z_MAX, Z_MAX, levels - 1), [np.inf]])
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
    phases: np.ndarray = field(default_factory=lambda: np.empty(0))  # the points' leg phases [m]
    # Over the transitions among points, probability-weighted: the squared change of the leg
    # phase in the walker's step, and between its result and the point it goes to; their weight.
    phase_step_ss: float = 0.0
    phase_snap_ss: float = 0.0
    phase_weight: float = 0.0

    def phase_moves(self) -> tuple[float, float] | tuple[None, None]:
        """The root-mean-square change of the leg phase [m] in the walker's step (result less
        the point it started from) and in the chain's snapping (the point it goes to less the
        result), over the transitions among points, weighted by their probabilities: how far
        the chain moves the phase beyond what the walker does (docs/mesh.md)."""
        if not self.phase_weight > 0:
            return None, None
        return (math.sqrt(self.phase_step_ss / self.phase_weight),
                math.sqrt(self.phase_snap_ss / self.phase_weight))

    def matrix(self):
        """Q, the transient block (scipy CSR; duplicates summed)."""
        from scipy.sparse import csr_matrix

        frm, to, p = (np.concatenate([r[k] for r in self.rows]) if self.rows else np.empty(0)
                      for k in range(3))
        return csr_matrix((p, (frm.astype(np.int64), to.astype(np.int64))),
                          shape=(self.points, self.points))


class _Mesh:
    """One walker's chain (module docstring): its points' states and coordinates, and the tree
    that finds a state's nearest point."""

    def __init__(self, config: Config, levels: int, radius: float, max_points: int):
        self.config = config
        self.sigma = config.terrain.terrain_sigma
        self.phi = config.walker.phi
        self.z, self.p = quantized_normal(levels)
        self.radius = radius
        self.max_points = max_points
        self.model = transition_model(config)
        self.options = _options(config.replace(**tolerances(config)))
        self.t_step = 2 * config.run.stall_time + 1.0  # a step takes less, or the walker stalled
        self.spread = np.ones(N_MARKOV)
        self.metric = np.eye(N_MARKOV)  # T: distances are |T (x - x')| in scaled coordinates
        self.risk = None  # the risk coordinate's quadratic coefficients (None: not fitted yet)
        self.coords = np.empty((0, N_MARKOV + 1))
        self.tree = None
        y0, d0 = start_state(config)
        self.gap0 = markov_coordinates(y0[None, :], d0[None, :], self.phi)[0, GAP]
        self.spacing = leg_spacing(config)
        self.phases = np.empty(0)  # the points' leg phases [m]

    def phase_of(self, y: np.ndarray, data: np.ndarray) -> np.ndarray:
        """The states' leg phases [m] (:func:`leg_phase`, from the start's gap), rows."""
        return leg_phase(markov_coordinates(y, data, self.phi)[:, GAP], self.gap0, self.spacing)

    def scaled(self, y: np.ndarray, data: np.ndarray) -> np.ndarray:
        """:func:`markov_coordinates` over their spread among the samples (the offsets over
        sigma), rows."""
        return markov_coordinates(y, data, self.phi) / self.spread

    def coordinates(self, y: np.ndarray, data: np.ndarray) -> np.ndarray:
        """The coordinates the nearest point is found in (module docstring, "Distances"): the
        scaled state through the metric, then the weighted log-odds of failing on the next
        step that the risk fit predicts."""
        x = self.scaled(y, data)
        return np.column_stack([x @ self.metric.T, RISK_WEIGHT * predicted_risk(self.risk, x)])

    def add(self, coords: np.ndarray) -> np.ndarray:
        """New points at ``coords``; their indices."""
        from scipy.spatial import cKDTree

        first = len(self.coords)
        self.coords = np.concatenate([self.coords, coords])
        if len(self.coords) > self.max_points:
            raise ParameterError(f"the mesh grew past {self.max_points} points before covering "
                                 f"the reachable set: use a larger radius or fewer levels")
        self.tree = cKDTree(self.coords)
        return np.arange(first, len(self.coords))

    def assign(self, y: np.ndarray, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each state's mesh point (its nearest), and the rows that made new points: those
        farther than ``radius`` from every point, thinned among themselves to one per cell of
        side ``radius`` (the others of a cell go to its new point)."""
        c = self.coordinates(y, data)
        dist, to = self.tree.query(c)
        far = np.flatnonzero(dist > self.radius)
        if len(far) == 0:
            return to, np.empty(0, dtype=np.int64)
        keys = np.floor(c[far] / self.radius).astype(np.int64)
        keys = np.ascontiguousarray(keys).view(np.dtype((np.void, 8 * keys.shape[1]))).ravel()
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        new = far[first]
        ids = self.add(c[new])
        to[far] = ids[inverse.ravel()]
        return to, new



def markov_coordinates(y: np.ndarray, data: np.ndarray, phi: float) -> np.ndarray:
    """The Markov state at front touchdowns (rows), unscaled: angles and rates, the feet's gap
    along the slope [m], the time since the rear's last forward touchdown [s] (the run state's
    D_LAST_STEP, kept relative to the touchdown), the front and rear stance lines' offsets and
    the rear's pending one [m]. The previous feet's lines (D_PREV, where a backward touchdown
    lands) are left out: each point carries its own in its run state, and adding them to the
    distance made the mesh worse (module docstring)."""
    feet = data[:, K.D_FEET:K.D_FEET + 4]
    gap = along_slope(feet[:, 2] - feet[:, 0], feet[:, 3] - feet[:, 1], phi)
    return np.column_stack([y[:, :K.N_MECH], gap, -data[:, K.D_LAST_STEP + K.REAR],
                            data[:, K.D_OFFSET[K.FRONT]], data[:, K.D_OFFSET[K.REAR]],
                            data[:, K.D_NEXT[K.REAR]]])


def leg_spacing(config: Config) -> float:
    """The distance between a wheel's neighbouring feet, 2 R sin(pi / N) [m]: the period of the
    leg phase."""
    return 2 * config.walker.R * math.sin(math.pi / config.walker.N)


def leg_phase(gap: np.ndarray, gap0: float, spacing: float) -> np.ndarray:
    """The leg phase [m]: the feet's gap along the slope less the start's ``gap0``, modulo the
    leg ``spacing``, in [-spacing / 2, spacing / 2). Where the rear foot stands within its legs'
    cycle, seen from the front foot; neutral in the return map (multiplier 1), it wanders on
    rough ground (docs/mesh.md, "The walker's leg phase wanders")."""
    return (np.asarray(gap) - gap0 + spacing / 2) % spacing - spacing / 2


def largest_empty_arc(phases: np.ndarray, spacing: float) -> float:
    """The longest arc of the leg phase's circle (length ``spacing``) that holds none of
    ``phases`` [m]: the whole circle without a phase."""
    p = np.sort(np.asarray(phases, dtype=float) % spacing)
    if p.size == 0:
        return spacing
    return float(max(np.max(np.diff(p), initial=0.0), p[0] + spacing - p[-1]))


#: Front steps over which the chain's wandering of the leg phase is measured (phase_wander).
PHASE_LAG = 200


def phase_wander(Q, phases: np.ndarray, spacing: float, lag: int = PHASE_LAG) -> float | None:
    """The root-mean-square change of the leg phase [m] along the chain's paths of ``lag``
    steps that do not fail, from its points taken alike, over the square root of ``lag``: for a
    random walk, its change per step at any lag. Each transition moves the phase by the
    difference of its two points' ``phases`` on the circle of length ``spacing``, and a path's
    change is the sum of its moves, so the phase may go round the circle. ``Q``: the transitions
    among the points (:meth:`Chain.matrix`). None where every path fails within ``lag``."""
    from scipy.sparse import csr_matrix

    Q = Q.tocoo()
    move = leg_phase(phases[Q.col] - phases[Q.row], 0.0, spacing)
    shape = Q.shape
    D1 = csr_matrix((Q.data * move, (Q.row, Q.col)), shape=shape)
    D2 = csr_matrix((Q.data * move ** 2, (Q.row, Q.col)), shape=shape)
    Q = Q.tocsr()
    alive = np.ones(shape[0])  # P_i(no failure in n steps)
    first = np.zeros(shape[0])  # E_i[change; no failure]
    second = np.zeros(shape[0])  # E_i[change^2; no failure]
    for _ in range(lag):
        alive, first, second = (Q @ alive, D1 @ alive + Q @ first,
                                D2 @ alive + 2 * (D1 @ first) + Q @ second)
    if not np.sum(alive) > 0:
        return None
    return math.sqrt(max(float(np.sum(second) / np.sum(alive)), 0.0) / lag)


def transition_model(config: Config) -> np.ndarray:
    """The model vector of one transition: the walker's, with a step terrain of ``_DRAWS``
    offsets per wheel, all 0. The draws a step meets are set in its run state instead (the
    front's in D_NEXT); the rear's after its touchdown is the next state's, set per branch."""
    return with_ground(pack(config).model, np.zeros(2 * _DRAWS), _DRAWS)


def _options(config: Config) -> tuple:
    """The kernel's options of one transition (a tuple, for the workers): ``config``'s
    tolerances (the mesh's: :func:`.mfpt.tolerances`) and a budget of STEP_BUDGET integrator
    steps."""
    from ..simulate import kernel_options

    return tuple(kernel_options(config.run, STEP_BUDGET))


def _step_chunk(model, rear_draws, datas, ys, t_end, options):
    """One chunk of transitions (in a worker): outcome, cause, state, run state (the rear's last
    step relative to the new touchdown) and the rear's touchdowns of each, the seconds they
    took, and each step's duration."""
    from .._kernel.interrupt import call_deferring_sigint, redeliver_sigint

    models = np.repeat(np.asarray(model)[None, :], len(ys), axis=0)
    draws = np.asarray(rear_draws, dtype=float).reshape(len(ys), -1)
    models[:, K.P_GROUND:K.P_GROUND + draws.shape[1]] = draws  # the rear's next offsets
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
    offset ``fronts[i]`` [m], the rear drawing ``rear_draws[i]`` (default 0; a row of two: its
    next two) at its touchdowns there, in
    this process: (outcome, cause, t_final, y, data, n_rear) arrays, a row per start, the data's
    rear last step relative to the new touchdown. For the mesh and the gait sensitivity (whose
    walker may be driven by the phase controller, clocked by the front's touchdowns)."""
    if config.terrain.terrain != "steps":
        raise ParameterError("front_steps needs the step terrain (terrain = steps)")
    datas = np.array(datas, dtype=float)
    datas[:, K.D_NEXT[K.FRONT]] = fronts
    datas[:, K.D_DRAWS[K.REAR]] = 0.0
    datas[:, K.D_DRAWS[K.FRONT]] = 0.0
    draws = np.zeros(len(ys)) if rear_draws is None else np.asarray(rear_draws, dtype=float)
    res = _step_chunk(transition_model(config), draws, datas, np.asarray(ys, dtype=float),
                      2 * config.run.stall_time + 1.0, _options(config))
    return res[0], res[1], res[6], res[2], res[3], res[4]


def _simulate(mesh: _Mesh, executor, ys, datas, fronts, rear_draws, chain: Chain):
    """One front step from each (ys[i], datas[i]), the front landing on offset fronts[i] and the
    rear drawing rear_draws[i] = (its next offset after its first touchdown, after its second) at
    its touchdowns there, in chunks on the executor."""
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


def _transitions(mesh, chain, executor, ys, datas, fronts, weights, sources):
    """Simulate one step from each row, over the rear's draws at its touchdowns in the step: the
    steps that reach the next front touchdown (their state, run state, probability and source
    row; source -1: the start's). The others fail: they go to the absorbing state.

    The rear's next offset is drawn at its touchdown and steers the rest of the step (its next
    leg must not have met that line when the front lands), so it is drawn inside the step, never
    set afterwards. A row is simulated with the rear's draws 0; where the rear landed, again for
    each level of its first draw; where it then landed twice, for each level of the second (a
    third touchdown meets 0)."""
    L = len(mesh.z)
    levels = mesh.sigma * mesh.z
    done = []
    rows = (ys, datas, fronts, np.zeros((len(ys), 2)), weights, sources)
    for stage in range(3):
        y, d, f, draws, w, src = rows
        if len(y) == 0:
            break
        outcome, cause, y1, d1, n_rear = _simulate(mesh, executor, y, d, f, draws, chain)
        final = n_rear <= stage if stage < 2 else np.ones(len(y), dtype=bool)
        done.append((outcome[final], cause[final], y1[final], d1[final], w[final], src[final],
                     n_rear[final]))
        more = np.flatnonzero(~final)
        if len(more) == 0:
            break
        chain.double_rear += len(more) if stage == 1 else 0
        rep = np.repeat(more, L)
        next_draws = draws[rep].copy()
        next_draws[:, stage] = np.tile(levels, len(more))
        rows = (y[rep], d[rep], f[rep], next_draws,
                np.repeat(w[more], L) * np.tile(mesh.p, len(more)), src[rep])
    outcome, cause, y_out, data_out, wb, sb, n_rear = (np.concatenate([part[k] for part in done])
                                                       for k in range(7))
    stepped = (outcome == K.WALKING) & (cause == K.EndCause.FRONT_STEPS.value)
    chain.triple_rear += int(np.sum(n_rear[stepped] > 2))
    s = np.flatnonzero(stepped)
    return y_out[s], data_out[s], wb[s], sb[s]


def _record(mesh, chain, yb, db, wb, sb):
    """Send the steps' results to their mesh points, record the transitions (and how they move
    the leg phase) and return the new points' states."""
    to, new = mesh.assign(yb, db)
    chain.points = len(mesh.coords)
    phase = mesh.phase_of(yb, db)
    mesh.phases = np.concatenate([mesh.phases, phase[new]])
    start = sb < 0
    if np.any(start):
        chain.initial = (to[start], wb[start])
    inner = ~start
    if np.any(inner):
        chain.rows.append((sb[inner], to[inner], wb[inner]))
        w = wb[inner]
        step = leg_phase(phase[inner] - mesh.phases[sb[inner]], 0.0, mesh.spacing)
        snap = leg_phase(mesh.phases[to[inner]] - phase[inner], 0.0, mesh.spacing)
        chain.phase_step_ss += float(np.sum(w * step ** 2))
        chain.phase_snap_ss += float(np.sum(w * snap ** 2))
        chain.phase_weight += float(np.sum(w))
    return yb[new], db[new]


def _branches(mesh, ys, datas, ids):
    """Each state's rows for its transitions: one per level of the front's next offset."""
    L = len(mesh.z)
    return (np.repeat(ys, L, axis=0), np.repeat(datas, L, axis=0),
            np.tile(mesh.sigma * mesh.z, len(ids)), np.tile(mesh.p, len(ids)),
            np.repeat(ids, L))


def start_state(config: Config) -> tuple[np.ndarray, np.ndarray]:
    """The start as a transition's starting point: its state vector and run state, the rear's
    stall clock starting with the run (the rear's pending offset, D_NEXT, is the caller's)."""
    start = rest_state(config)
    d0 = np.array(pack(config, start).data)
    d0[K.D_LAST_STEP + K.REAR] = 0.0  # the rear's stall clock starts with the run
    return start_vector(config, start), d0


def _start(mesh: _Mesh):
    """The start's rows: its state, with each pair of quantized first offsets (rear, front) and
    their probability."""
    y0, d0 = start_state(mesh.config)
    L = len(mesh.z)
    ys = np.repeat(y0[None, :], L * L, axis=0)
    datas = np.repeat(d0[None, :], L * L, axis=0)
    datas[:, K.D_NEXT[K.REAR]] = np.tile(mesh.sigma * mesh.z, L)
    fronts = np.repeat(mesh.sigma * mesh.z, L)
    weights = np.repeat(mesh.p, L) * np.tile(mesh.p, L)
    return y0, d0, ys, datas, fronts, weights


def sample(mesh: _Mesh, executor, n: int, seed: int, chain: Chain):
    """The states at ``n`` front touchdowns of walkers on the unquantized step terrain, each
    restarted at the start when it fails (their draws from ``default_rng(seed)``), about
    STEPS_PER_WALKER touchdowns each: long enough that they sample where the chain spends its
    time, not only the start's transient."""
    rng = np.random.default_rng(seed)
    y0, d0 = start_state(mesh.config)
    walkers = min(n, max(MIN_WALKERS, n // STEPS_PER_WALKER))
    ys = np.repeat(y0[None, :], walkers, axis=0)
    datas = np.repeat(d0[None, :], walkers, axis=0)
    datas[:, K.D_NEXT[K.REAR]] = mesh.sigma * rng.standard_normal(walkers)
    out_y, out_d = [], []
    got = 0
    while got < n:
        fronts = mesh.sigma * rng.standard_normal(walkers)
        draws = mesh.sigma * rng.standard_normal((walkers, 2))
        outcome, cause, y1, d1, _ = _simulate(mesh, executor, ys, datas, fronts, draws, chain)
        ok = (outcome == K.WALKING) & (cause == K.EndCause.FRONT_STEPS.value)
        out_y.append(y1[ok])
        out_d.append(d1[ok])
        got += int(ok.sum())
        ys = np.where(ok[:, None], y1, y0[None, :])
        datas = np.where(ok[:, None], d1, d0[None, :])
        restart = np.flatnonzero(~ok)
        datas[restart, K.D_NEXT[K.REAR]] = mesh.sigma * rng.standard_normal(len(restart))
    return np.concatenate(out_y)[:n], np.concatenate(out_d)[:n]


def build_chain(mesh: _Mesh, executor, samples: int, seed: int, progress=None) -> Chain:
    """The chain over the reachable set (module docstring): the samples and the start are
    stepped, the metric and the risk fitted to those steps, then every result sent to its
    nearest point; with a finite radius the new points' steps follow, generation by generation."""
    chain = Chain()
    y_s, d_s = sample(mesh, executor, samples, seed, chain)
    raw = markov_coordinates(y_s, d_s, mesh.phi)
    mesh.phases = mesh.phase_of(y_s, d_s)
    spread = np.maximum(raw.std(axis=0), 1e-3 * np.maximum(np.abs(raw).max(axis=0), 1e-9))
    spread[-N_LINES:] = mesh.sigma
    mesh.spread = spread
    n = len(y_s)
    L = len(mesh.z)
    _, _, ys, datas, fronts, weights = _start(mesh)
    rows = [np.concatenate(parts) for parts in zip(
        _branches(mesh, y_s, d_s, np.arange(n)),
        (ys, datas, fronts, weights, np.full(L * L, -1, np.int64)))]
    chain.generations = 1
    if progress is not None:
        progress(chain)
    yb, db, wb, sb = _transitions(mesh, chain, executor, *rows)
    x = raw / spread  # the samples, scaled (mesh.scaled)
    inner = sb >= 0
    mesh.metric = fit_metric(x, mesh.scaled(yb[inner], db[inner]), sb[inner], wb[inner])
    survival = np.bincount(sb[inner], weights=wb[inner], minlength=n)
    mesh.risk = fit_risk(x, 1.0 - survival)
    mesh.add(mesh.coordinates(y_s, d_s))
    frontier_y, frontier_d = _record(mesh, chain, yb, db, wb, sb)
    first_id = n
    while len(frontier_y):
        ids = np.arange(first_id, first_id + len(frontier_y))
        first_id += len(frontier_y)
        chain.generations += 1
        if progress is not None:
            progress(chain)
        step = _transitions(mesh, chain, executor, *_branches(mesh, frontier_y, frontier_d, ids))
        frontier_y, frontier_d = _record(mesh, chain, *step)
    chain.phases = mesh.phases
    return chain


def quadratic_features(x: np.ndarray) -> np.ndarray:
    """1, the coordinates and their products (each pair once), rows."""
    i, j = np.triu_indices(x.shape[1])
    return np.column_stack([np.ones(len(x)), x, x[:, i] * x[:, j]])


def fit_metric(x: np.ndarray, x_next: np.ndarray, source: np.ndarray,
               weight: np.ndarray) -> np.ndarray:
    """T of the distances |T (x - x')| (module docstring, "Distances"): the least-squares linear
    map A of the mean next state on the state (the steps from the samples, weighted by their
    probabilities), and T with T^T T = sum_{k=1..MEMORY} (A^k)^T A^k, scaled so that its
    strongest direction has weight 1: a difference counts by what it still changes in the next
    MEMORY states, so that a difference the walker forgets in one step costs little."""
    w = np.sqrt(weight)[:, None]
    design = np.column_stack([x[source], np.ones(len(source))]) * w
    coef, *_ = np.linalg.lstsq(design, x_next * w, rcond=None)
    A = coef[:-1].T
    gram = np.zeros((x.shape[1], x.shape[1]))
    power = A.copy()
    for _ in range(MEMORY):
        gram += power.T @ power
        power = A @ power
    ev, vectors = np.linalg.eigh(gram)
    ev = np.maximum(ev, 0.0)
    if not ev.max() > 0:
        return np.eye(x.shape[1])
    return (vectors * np.sqrt(ev / ev.max())).T


def fit_risk(x: np.ndarray, failure: np.ndarray) -> np.ndarray:
    """The risk coordinate's coefficients: a least-squares quadratic in the scaled state of the
    log-odds of failing on the next step, fitted to the samples' exact (quantized) one-step
    failure probabilities, clipped to [RISK_FLOOR, 1 - RISK_FLOOR]."""
    p = np.clip(failure, RISK_FLOOR, 1.0 - RISK_FLOOR)
    coef, *_ = np.linalg.lstsq(quadratic_features(x), np.log(p / (1.0 - p)), rcond=1e-8)
    return coef


def predicted_risk(coef: np.ndarray | None, x: np.ndarray) -> np.ndarray:
    """The fitted log-odds of failing on the next step at scaled states ``x`` (rows), within
    the floor's range; zeros before the fit."""
    if coef is None:
        return np.zeros(len(x))
    bound = math.log((1.0 - RISK_FLOOR) / RISK_FLOOR)
    return np.clip(quadratic_features(x) @ coef, -bound, bound)


# ---- solving it -----------------------------------------------------------------------------------


def solve(chain: Chain) -> dict[str, float]:
    """lambda_2 (the largest eigenvalue of the transient block Q), the metastable MFPT
    1 / (1 - lambda_2), and the expected front steps from the start (module docstring)."""
    n = chain.points
    if n == 0:  # every start fails before its first front touchdown
        return {"lambda2": 0.0, "mfpt_stationary": 1.0, "mfpt_steps": 0.0}
    Q = chain.matrix()
    lam2 = _perron(Q)
    finite = fails_surely(Q)
    visits = np.full(n, math.inf)
    if np.any(finite):
        visits[finite] = expected_visits(Q[finite][:, finite])
    to, p = chain.initial if chain.initial else (np.empty(0, dtype=int), np.empty(0))
    reached = p > 0
    steps = float(np.sum(p[reached] * visits[to[reached]]))
    stationary = (math.inf if lam2 >= 1.0 - LEAK or not np.all(finite)
                  else 1.0 / (1.0 - lam2))
    return {"lambda2": lam2, "mfpt_stationary": stationary, "mfpt_steps": steps}


def fails_surely(Q) -> np.ndarray:
    """The points from which the chain fails with probability 1: those that cannot reach a set
    of points without a way to failure (a closed class that never fails: from there, and from
    every point that can reach it, the expected steps are infinite and (I - Q) is singular). A
    point leaks to failure where its row sums to less than 1 - LEAK."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    n = Q.shape[0]
    rev = Q.T.tocsr()
    rev_rows = np.repeat(np.arange(n), np.diff(rev.indptr))

    def reaching(targets: np.ndarray) -> np.ndarray:
        """The points with a path to one of ``targets`` (themselves included): a search from an
        extra node n, linked to the targets, over the reversed transitions."""
        rows = np.concatenate([rev_rows, np.full(len(targets), n)])
        cols = np.concatenate([rev.indices, targets])
        graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1))
        found = np.zeros(n + 1, dtype=bool)
        found[breadth_first_order(graph, n, directed=True, return_predecessors=False)] = True
        return found[:n]

    leaks = np.asarray(Q.sum(axis=1)).ravel() < 1.0 - LEAK
    never = ~reaching(np.flatnonzero(leaks))
    if not np.any(never):
        return np.ones(n, dtype=bool)
    return ~reaching(np.flatnonzero(never))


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
    Direct (SuperLU) for small chains. For large ones GMRES, first without a preconditioner:
    I - Q of a metastable chain has one eigenvalue near 0 (1 - lambda_2) and the others near 1
    (the chain mixes much faster than it fails), which GMRES resolves in a few dozen iterations
    (33 on the 8000-point mesh at sigma 0.03: 0.08 s, where an incomplete LU took 16 s for the
    same numbers to 2e-12). Where that does not converge, with an incomplete-LU preconditioner
    (I - Q is an M-matrix, which ILU handles well). Each checked by its residual."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import spilu, spsolve

    n = Q.shape[0]
    A = (identity(n, format="csc") - Q.tocsc()).tocsc()
    b = np.ones(n)
    if n <= 4000:
        return np.asarray(spsolve(A, b))
    x = gmres_visits(A.tocsr(), b, None, rtol, PLAIN_RESTARTS)
    if x is None:
        x = gmres_visits(A, b, spilu(A, drop_tol=1e-7, fill_factor=20), rtol, 200)
    if x is None:
        raise RuntimeError("the mesh's visits did not converge (GMRES, with and without an "
                           "incomplete-LU preconditioner)")
    return x


#: Restarts (of 100 iterations) of the unpreconditioned GMRES before the incomplete LU.
PLAIN_RESTARTS = 20


def gmres_visits(A, b: np.ndarray, ilu, rtol: float, restarts: int) -> np.ndarray | None:
    """GMRES for A x = b (restart 100), preconditioned by ``ilu`` (scipy's ``spilu``) or by
    nothing (None); x, or None where its residual is not finite, or where it stopped with a
    relative residual above 1e3 rtol and above what double precision allows, 100 u max|x| (u the
    unit roundoff; the rows of A = I - Q sum to at most 2 in absolute value, so b - A x is
    computed to about u max|x|): on a chain that fails once in 1e7 steps the visits are 1e7 and
    a residual of 1e-12 cannot be reached. The relative error of x is then about its relative
    residual (the error along the slow direction is the residual over 1 - lambda_2, x of the
    size 1 / (1 - lambda_2))."""
    from scipy.sparse.linalg import LinearOperator, gmres

    n = len(b)
    if ilu is None:
        x, info = gmres(A, b, rtol=rtol, atol=0.0, restart=100, maxiter=restarts)
    else:
        x, info = gmres(A, b, x0=ilu.solve(b), M=LinearOperator((n, n), ilu.solve), rtol=rtol,
                        atol=0.0, restart=100, maxiter=restarts)
    residual = float(np.linalg.norm(A @ x - b) / np.linalg.norm(b))
    floor = 100 * np.finfo(float).eps * float(np.max(np.abs(x)))
    if not math.isfinite(residual) or (info != 0 and residual > max(1e3 * rtol, floor)):
        return None
    return x


def check_mesh_config(config: Config) -> None:
    t = config.terrain
    if t.terrain != "steps" or not t.terrain_sigma > 0:
        raise ParameterError("the mesh method needs the step terrain: terrain = steps and "
                             "terrain_sigma > 0 (docs/model.md, Stochastic stability)")
    if config.driven:
        raise ParameterError("the mesh method needs a passive spine: a driven spine's strokes "
                             "depend on time, which the touchdown state does not hold")


def mesh_mfpt(config: Config, *, seed: int = 0, workers: int | None = None,
              progress: bool = False, levels: int = LEVELS, samples: int = SAMPLES,
              radius: float = RADIUS, coarse: int = COARSE, max_points: int = MAX_POINTS):
    """The mesh method's MFPT of ``config``'s walker on its step terrain from ``samples``
    sampled touchdowns (the sampling's draws from ``seed``), and from ``samples // coarse`` for
    the convergence check (an ``analysis.mfpt_stats.MfptResult`` whose ``mesh`` holds the numbers)."""
    from ..studies.executors import choose_executor

    check_mesh_config(config)
    if not (isinstance(radius, (int, float)) and radius > 0):
        raise ParameterError(f"the mesh needs a radius > 0; got {radius!r}")
    if not (isinstance(samples, int) and isinstance(coarse, int) and coarse > 1
            and samples // coarse >= 100):
        raise ParameterError(f"the mesh needs samples // coarse >= 100 (integers, coarse > 1); "
                             f"got samples = {samples!r}, coarse = {coarse!r}")
    report = _reporter() if progress else None
    out = {}
    with choose_executor(workers, None, None) as executor:
        for name, n in (("coarse", samples // coarse), ("fine", samples)):
            t0 = time.perf_counter()
            mesh = _Mesh(config, levels, radius, max_points)
            chain = build_chain(mesh, executor, n, seed, report)
            out[name] = {**solve(chain), "mesh_points": chain.points, "samples": n,
                         "generations": chain.generations,
                         "steps_simulated": chain.steps_simulated,
                         "double_rear_steps": chain.double_rear,
                         "triple_rear_steps": chain.triple_rear, "kernel_s": chain.kernel_s,
                         **_phase_numbers(chain, leg_spacing(config)),
                         "build_s": time.perf_counter() - t0}
    fine, rough = out["fine"], out["coarse"]
    numbers = {"mfpt_steps": fine["mfpt_steps"], "mfpt_stationary": fine["mfpt_stationary"],
               "lambda2": fine["lambda2"], "mesh_points": fine["mesh_points"],
               "samples": samples, "radius": radius if math.isfinite(radius) else None,
               "levels": levels,
               "mfpt_steps_coarse": rough["mfpt_steps"],
               "mfpt_stationary_coarse": rough["mfpt_stationary"],
               "lambda2_coarse": rough["lambda2"], "mesh_points_coarse": rough["mesh_points"],
               "samples_coarse": rough["samples"],
               "steps_simulated": fine["steps_simulated"] + rough["steps_simulated"],
               "leg_spacing_m": leg_spacing(config), "phase_empty_m": fine["phase_empty_m"],
               **{key: fine[key] for key in ("phase_step_m", "phase_snap_m", "phase_wander_m")},
               "double_rear_steps": fine["double_rear_steps"],
               "triple_rear_steps": fine["triple_rear_steps"],
               "build_s": fine["build_s"], "build_s_coarse": rough["build_s"]}
    result = MfptResult("mesh", None, kernel_s=fine["kernel_s"] + rough["kernel_s"],
                        mesh=numbers, tolerances=tolerances(config))
    for line in mesh_warnings(result.to_dict()):
        warnings.warn(line.removeprefix("warning: "), MeshWarning, stacklevel=2)
    return result


def _phase_numbers(chain: Chain, spacing: float) -> dict:
    """How the chain's points cover the leg phase and how it moves it (docs/mesh.md); None
    where the chain holds no points' phases."""
    if len(chain.phases) == 0:
        return dict.fromkeys(("phase_empty_m", "phase_step_m", "phase_snap_m", "phase_wander_m"))
    step, snap = chain.phase_moves()
    return {"phase_empty_m": largest_empty_arc(chain.phases, spacing), "phase_step_m": step,
            "phase_snap_m": snap,
            "phase_wander_m": phase_wander(chain.matrix(), chain.phases, spacing)}


#: The mesh's two resolutions further apart than this factor get a warning: not converged.
MESH_SPREAD = 1.5
#: A mesh whose points leave an arc of the leg phase longer than this share of the leg spacing
#: empty gets a warning: its stationary MFPT is not that of a walker that forgot its start.
PHASE_EMPTY = 0.1


class MeshWarning(UserWarning):
    """A mesh MFPT that is not what it seems (:func:`mesh_warnings`)."""


def mesh_warnings(out: dict) -> list[str]:
    """The lines that tell a mesh MFPT for what it is. An infinite one: the mesh holds no path to
    failure from the start, which says that its points miss the states the walker fails from,
    not that the walker never fails. Two finite ones more than MESH_SPREAD apart: the mesh has
    not converged (docs/how-to/rough-ground.md). Points that leave more than PHASE_EMPTY of the
    leg phase's circle empty (``phase_empty_m``): the chain's stationary MFPT is not that of a
    walker that has forgotten its start (docs/mesh.md). ``out``: the numbers of a mesh result
    (``MfptResult.to_dict()``; anything else gives none). :func:`mesh_mfpt` warns them
    (MeshWarning), ``spinewalk mfpt`` prints them on stderr."""
    if out.get("method") != "mesh":
        return []
    lines = []
    for key, points in (("mfpt_steps", "mesh_points"), ("mfpt_steps_coarse", "mesh_points_coarse")):
        if math.isinf(out[key]):
            lines.append(f"warning: the {out[points]}-point mesh holds no path to failure from "
                         f"the start ({key} is infinite): its points miss the states this walker "
                         f"fails from, which does not mean it never fails; use more samples "
                         f"(--samples) or Monte Carlo (docs/how-to/rough-ground.md)")
    fine, coarse = out["mfpt_steps"], out["mfpt_steps_coarse"]
    if math.isfinite(fine) and math.isfinite(coarse) and max(fine, coarse) > 0:
        low, high = sorted((fine, coarse))
        ratio = high / low if low > 0 else math.inf  # 0: every start fails before a step
        if ratio > MESH_SPREAD:
            lines.append(f"warning: the {out['mesh_points']}-point and "
                         f"{out['mesh_points_coarse']}-point meshes give {fine:.4g} and "
                         f"{coarse:.4g} steps, {ratio:.3g} times apart: the mesh has not "
                         f"converged; use more samples (--samples) or check it against Monte Carlo "
                         f"(docs/how-to/rough-ground.md)")
    empty, spacing = out.get("phase_empty_m"), out.get("leg_spacing_m")
    if empty is not None and spacing and empty > PHASE_EMPTY * spacing:
        lines.append(f"warning: the mesh's points leave {empty:.3g} m of the {spacing:.3g} m of "
                     f"leg phase empty: its chain never enters those phases, which the walker "
                     f"wanders into, so its stationary MFPT is that of a walker kept out of them, "
                     f"not of one that has forgotten its start (docs/mesh.md)")
    return lines


def _reporter():
    import sys

    def report(chain: Chain) -> None:
        print(f"mesh: generation {chain.generations}, {chain.points} points", file=sys.stderr,
              flush=True)

    return report

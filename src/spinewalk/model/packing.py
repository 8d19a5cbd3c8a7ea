"""The kernels' packed arrays from a checked configuration and a start state (docs/model.md).

``pack`` is the one place that turns the validated models into the two float arrays the compiled
kernels take (MuJoCo's mjModel / mjData split, ``spinewalk._kernel.layout.Packed``): the read-only
model vector and the run-state array (the stance feet, the last step times).
"""

from __future__ import annotations

import numpy as np

from .. import _kernel as K
from .geometry import State, extra_cable_records, natural_lengths
from .params import Config
from .terrain import ground_vector


def pack(config: Config, state: State | None = None, ground_scale: int = 1) -> K.Packed:
    """The kernels' arrays (layout in ``spinewalk._kernel.layout``): the read-only model vector
    from ``config`` and the run-state array, with the stance feet of ``state`` (zeros without one,
    for kernels that set the feet themselves, e.g. per time-series sample). The model vector ends
    with the ground (``model.terrain.ground_vector``, drawn ``ground_scale`` times as far as a
    run is first expected to go)."""
    w, s, r, act = config.walker, config.spine, config.run, config.actuation
    ground = ground_vector(config, ground_scale)
    extra = extra_cable_records(config)
    p = np.zeros(K.P_SIZE + ground.arrays.size + extra.size)
    p[K.P_M] = w.m
    p[K.P_I] = w.I
    p[K.P_R] = w.R
    p[K.P_L] = w.L
    p[K.P_ML] = w.m_l
    p[K.P_LC] = w.lc
    p[K.P_IL] = w.Il
    p[K.P_G] = w.g
    p[K.P_PHI] = w.phi
    p[K.P_K] = s.k
    p[K.P_C] = s.c
    p[K.P_A] = s.a
    p[K.P_ALPHA0] = w.alpha0
    laws = s.laws
    p[K.P_CABLE] = _law_code(any(law.law == "tension_only" for law in laws)
                             or any(extra[:, K.EX_LAW] == K.CABLE_TENSION_ONLY))
    for j, law in enumerate(laws):
        p[K.P_CABLE_K + j] = law.k
        p[K.P_CABLE_C + j] = law.c
        p[K.P_CABLE_LAW + j] = _law_code(law.law == "tension_only")
    for half, body in enumerate(w.bodies):
        p[K.P_MASS[half]] = body.m
        p[K.P_HUB_I[half]] = body.I
        p[K.P_ROD_M[half]] = body.m_l
        p[K.P_ROD_LC[half]] = body.l_c
        p[K.P_ROD_I[half]] = body.I_l
    p[K.P_LN:K.P_LN + 4] = natural_lengths(config)
    p[K.P_STALL_TIME] = r.stall_time
    p[K.P_SLOW_TIME] = w.step_length / r.stall_speed if r.stall_speed > 0 else np.inf
    p[K.P_RATE_MAX] = r.rate_max
    p[K.P_CONTROL] = K.CONTROLLERS.index(act.controller)
    p[K.P_FREQ] = act.f
    p[K.P_T_RAMP] = act.t_ramp
    p[K.P_AMP:K.P_AMP + 4] = act.amplitudes
    p[K.P_PSI:K.P_PSI + 4] = act.phases
    p[K.P_SIN_PSI:K.P_SIN_PSI + 4] = np.sin(act.phases)
    p[K.P_COS_PSI:K.P_COS_PSI + 4] = np.cos(act.phases)
    p[K.P_TORQUE:K.P_TORQUE + 2] = act.torques
    p[K.P_PSI_T:K.P_PSI_T + 2] = act.torque_phases
    p[K.P_SIN_PSI_T:K.P_SIN_PSI_T + 2] = np.sin(act.torque_phases)
    p[K.P_COS_PSI_T:K.P_COS_PSI_T + 2] = np.cos(act.torque_phases)
    p[K.P_WORK_INDEX:K.P_WORK_INDEX + K.N_ACTUATORS] = -1.0
    for slot, j in enumerate(act.driven_actuators):
        p[K.P_WORK_INDEX + j] = K.NY + slot
    p[K.P_EXTRA_WORK] = K.NY + len(act.driven_actuators) if config.driven_extra_cables else -1.0
    p[K.P_TERRAIN] = ground.code
    p[K.P_TAN_PHI] = np.tan(w.phi)
    p[K.P_N_GROUND] = ground.n
    p[K.P_GROUND_END] = ground.end
    p[K.P_GROUND:K.P_GROUND + ground.arrays.size] = ground.arrays
    p[K.P_N_EXTRA] = len(extra)
    p[K.P_EXTRA] = K.P_GROUND + ground.arrays.size
    p[K.P_GROUND + ground.arrays.size:] = extra.ravel()
    data = np.zeros(K.D_SIZE)
    if state is not None:
        data[K.D_FEET:K.D_FEET + 4] = state.reduced()[1]
    if ground.code == K.TERRAIN_STEPS:  # on the plain slope, each wheel's first offset drawn
        for half in (K.REAR, K.FRONT):
            data[K.D_NEXT[half]] = ground.arrays[half * ground.n]
            data[K.D_DRAWS[half]] = 1.0
    return K.Packed(K.frozen(p), data)


def with_ground(model: np.ndarray, arrays: np.ndarray, n: int) -> np.ndarray:
    """A copy of model vector ``model`` with other ground arrays (``n`` per profile or wheel, as
    P_N_GROUND counts them), its extra cables moved behind them."""
    fixed = np.array(model[:K.P_SIZE])
    extra = np.asarray(model[int(model[K.P_EXTRA]):])
    fixed[K.P_N_GROUND] = n
    fixed[K.P_EXTRA] = K.P_SIZE + arrays.size
    return np.concatenate([fixed, arrays, extra])


def _law_code(tension_only: bool) -> float:
    return K.CABLE_TENSION_ONLY if tension_only else K.CABLE_LINEAR


def start_vector(config: Config, state: State) -> np.ndarray:
    """The kernels' start state y: ``state``'s reduced coordinates with E_damp = 0, and the work
    quadrature W_j = 0 of each driven actuator, cables then hinges
    (``Actuation.driven_actuators``; layout's ``P_WORK_INDEX``), then the driven extra cables'
    W_x = W_x+ = 0 (layout's ``P_EXTRA_WORK``)."""
    y0 = state.reduced()[0]
    n = len(config.actuation.driven_actuators)
    if config.driven_extra_cables:
        n += K.N_EXTRA_WORK
    return np.concatenate([y0, np.zeros(n)]) if n else y0


def actuator_work(config: Config, y: np.ndarray, data: np.ndarray) -> tuple[float, float]:
    """(W+, W_net) [J] of a run of ``config`` at its state ``y`` and run state ``data``: the
    positive and the net work of the actuators, cables, hinges and driven extra cables (0, 0 for
    a state without the work quadratures). Between two events no W_j - D_WORK_BASE_j changes
    sign (layout); the extra cables' W_x and W_x+ are whole."""
    driven = list(config.actuation.driven_actuators)
    if len(y) == K.NY:
        return 0.0, 0.0
    positive, net = 0.0, 0.0
    if driven:
        work = y[K.Y_WORK:K.Y_WORK + len(driven)]  # W_j of the driven actuators, in actuator order
        base = data[K.D_WORK_BASE + np.array(driven)]
        positive = data[K.D_WORK_POS] + np.maximum(work - base, 0.0).sum()
        net = work.sum()
    if config.driven_extra_cables:
        k = K.Y_WORK + len(driven)
        positive += y[k + 1]
        net += y[k]
    return float(positive), float(net)

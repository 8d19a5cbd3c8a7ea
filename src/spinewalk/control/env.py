"""The Gymnasium environment ``spinewalk/Walker-v0`` (docs/how-to/control.md): the walker whose
strokes an agent corrects, one front step (event mode) or ``control_dt`` seconds (continuous
mode) per environment step. Needs the optional ``gymnasium`` (``pip install 'spinewalk[rl]'``);
``import spinewalk`` registers the id once gymnasium is imported.

- **Action**: ``Box(-1, 1, (n,))``, one per correction in ``controls`` (docs/model.md's names,
  e.g. ``A_bottom``, ``T_rear``, ``psi_top``); action ``a_i`` sets the correction
  ``a_i * bound_i``: ``bound_i = amplitude_bound * |A_i|`` for an amplitude (the preset's nominal
  one), ``phase_bound`` [rad] for a phase. The correction blends in over the next front step
  (event mode) or the next ``control_dt`` (continuous mode) with the ramp's shape, so the strokes
  stay continuous.
- **Observation**: ``Box`` of ``8 + n + 2`` float32: the angles (rad, within +-pi) and rates
  (rad/s, within +-``rate_max``) theta_r, gamma_r, theta_f, gamma_f, then their rates; the
  current corrections over their bounds (within +-1); the last front step's period [s, 0 before
  the first, within 0..``stall_time``] and its step speed (the step length 2 R sin(pi/N) over
  that period, m/s, 0 before the first, within 0..10). Values are clipped into the box.
- **Reward**: the hubs' midpoint's progress along the mean slope over the environment step [m]
  minus ``work_weight`` times the positive actuator work over it divided by the walker's weight
  M g [J / N = m]: ``reward = dx - work_weight W+ / (M g)``, the step's share of a cost of
  transport.
- **Termination**: ``terminated`` when the walker fails (any outcome but walking: fell,
  collapsed, stalled, lifted off with ``stop_on_lift_off``, diverged); ``truncated`` after
  ``max_steps`` environment steps or at the run's ``t_end``.
- **Reset**: ``reset(seed=...)`` seeds the environment's generator; on random rough ground
  (``terrain_sigma > 0``) each episode's terrain seed is drawn from it, so an episode is a
  function of the seed.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .. import _kernel as K
from ..model.params import Config, ParameterError, make_config
from ..model.presets import Preset, get_preset
from .stepper import CORRECTIONS, Stepper, check_corrections

#: Largest observed step speed [m/s]: the observation box's bound (a walker with this model's
#: legs steps at ~1 m/s).
SPEED_MAX = 10.0
MODES = ("event", "continuous")


def _config(config: Config | str | dict | None, params: dict[str, Any]) -> Config:
    if config is None:
        config = "level-walker"
    if isinstance(config, str):
        return get_preset(config).config(**params)
    if isinstance(config, Preset):
        return config.config(**params)
    if isinstance(config, dict):
        return make_config(**{**config, **params})
    if isinstance(config, Config):
        return make_config(config, **params) if params else config
    raise ParameterError("config must be a Config, a preset's name, a dict of parameters or None")


class WalkerEnv(gym.Env):
    """The walker as a Gymnasium environment (module doc). ``config``: a Config, a preset's
    name (default ``level-walker``) or a dict of docs/model.md parameters, with ``params`` on
    top. ``controls``: the corrections the action sets (default: the amplitudes of the
    actuators the preset drives)."""

    metadata = {"render_modes": []}

    def __init__(self, config: Config | str | dict | None = None, *, mode: str = "event",
                 control_dt: float = 0.05, controls: tuple[str, ...] | None = None,
                 amplitude_bound: float = 0.5, phase_bound: float = 0.5,
                 work_weight: float = 1.0, max_steps: int = 1000, **params: Any):
        cfg = _config(config, params)
        if mode not in MODES:
            raise ParameterError(f"unknown mode '{mode}' (known: {', '.join(MODES)})")
        if mode == "continuous" and not control_dt > 0:
            raise ParameterError(f"control_dt must be > 0 s; got {control_dt}")
        if not max_steps >= 1:
            raise ParameterError(f"max_steps must be >= 1; got {max_steps}")
        if not (amplitude_bound > 0 and phase_bound > 0 and work_weight >= 0):
            raise ParameterError("amplitude_bound and phase_bound must be > 0, work_weight >= 0")
        act = cfg.actuation
        if controls is None:
            controls = tuple(CORRECTIONS[j] for j in act.driven_actuators)
        self.controls = tuple(controls)
        self._slots = np.array(check_corrections(cfg, self.controls), dtype=int)
        nominal = np.array(act.amplitudes + act.torques)
        self.bounds = np.array([amplitude_bound * abs(nominal[s]) if s < K.N_ACTUATORS
                                else phase_bound for s in self._slots])
        self.config = cfg
        self.mode = mode
        self.control_dt = float(control_dt)
        self.work_weight = float(work_weight)
        self.max_steps = int(max_steps)
        w, r = cfg.walker, cfg.run
        self._weight_N = 2 * (w.m + w.m_l) * w.g
        self._step_length = w.step_length
        n = len(self.controls)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        high = np.concatenate([np.full(4, np.pi), np.full(4, r.rate_max), np.ones(n),
                               [r.stall_time, SPEED_MAX]]).astype(np.float32)
        low = -high
        low[-2:] = 0.0
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._low, self._high = low.astype(float), high.astype(float)
        self._obs = np.empty(len(high))  # the observation's float64 work array
        # Rough ground drawn from a seed (random or step terrain): each episode draws its own.
        self._random_terrain = cfg.terrain.terrain_sigma > 0 and cfg.terrain.terrain_file is None
        self._stepper: Stepper | None = None

    # ---- Gymnasium's API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cfg = self.config
        if self._random_terrain:
            cfg = cfg.replace(terrain_seed=int(self.np_random.integers(2 ** 31 - 1)))
        self._episode_config = cfg
        self._stepper = Stepper(cfg, clock="phase" if self.mode == "event" else "time")
        self._n = 0
        self._speed = 0.0
        return self._observation(), self._info(None)

    def step(self, action):
        st = self._stepper
        if st is None or st.done or self._n >= self.max_steps:
            raise RuntimeError("the episode has ended: call reset()")
        a = np.minimum(np.maximum(np.asarray(action, dtype=float), -1.0), 1.0)
        target = st.target
        target[self._slots] = a * self.bounds
        if self.mode == "event":
            st.set_target(target)
            seg = st.advance()
        else:
            st.set_target(target, self.control_dt)
            seg = st.advance(self.control_dt)
        self._n += 1
        if not math.isnan(st.last_period_s):
            self._speed = self._step_length / st.last_period_s
        reward = seg.progress_m - self.work_weight * seg.work_pos_J / self._weight_N
        terminated = seg.failed
        truncated = not terminated and (st.done or self._n >= self.max_steps)
        return self._observation(target), float(reward), terminated, truncated, self._info(seg)

    # ---- what the agent sees ---------------------------------------------------------------------
    def _observation(self, target: np.ndarray | None = None) -> np.ndarray:
        """The observation now; ``target``: the corrections just set (else the stepper's)."""
        st = self._stepper
        if target is None:
            target = st.target
        period = 0.0 if math.isnan(st.last_period_s) else st.last_period_s
        obs = self._obs
        obs[:K.N_MECH] = st.y[:K.N_MECH]
        obs[K.N_MECH:-2] = target[self._slots] / self.bounds
        obs[-2] = period
        obs[-1] = self._speed
        obs[~np.isfinite(obs)] = 0.0  # a diverged state ends the episode: its last view
        np.minimum(obs, self._high, out=obs)
        np.maximum(obs, self._low, out=obs)
        return obs.astype(np.float32)

    def _info(self, seg) -> dict[str, Any]:
        st = self._stepper
        info = {"t_s": st.t, "n_steps_front": st.n_front_steps, "outcome": st.outcome.value,
                "actuator_work_J": st._work}
        if seg is not None:
            info.update(progress_m=seg.progress_m, work_pos_J=seg.work_pos_J,
                        cause=seg.cause.message)
        return info

    def trajectory(self):
        """The episode so far as a :class:`spinewalk.Trajectory` (events only: no time series)."""
        if self._stepper is None:
            raise RuntimeError("no episode yet: call reset()")
        return self._stepper.trajectory()

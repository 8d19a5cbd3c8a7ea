"""docs/model.md's measures, computed from a run's touchdown events.

All take the raw event records of the kernels (one row per impact, columns ``_kernel.layout.EV_*``).
"""

from __future__ import annotations

import numpy as np

from . import _kernel as K
from .model.geometry import along_slope
from .model.params import Config

N_EVAL_STEPS = 10  # the paper evaluates the last 10 steps


def forward_steps(events: np.ndarray, wheel: int) -> np.ndarray:
    """Rows of the forward touchdowns of ``wheel`` (0 rear, 1 front)."""
    mask = (events[:, K.EV_WHEEL] == wheel) & (events[:, K.EV_DIR] == 1)
    return events[mask]


def _hub_midpoint_along_slope(rows: np.ndarray, config: Config) -> np.ndarray:
    R = config.walker.R
    y = rows[:, K.EV_Y_AFTER_COLS]
    feet = rows[:, K.EV_FEET_AFTER_COLS]
    hx = 0.5 * (feet[:, 0] + R * np.sin(y[:, 0]) + feet[:, 2] + R * np.sin(y[:, 2]))
    hz = 0.5 * (feet[:, 1] + R * np.cos(y[:, 0]) + feet[:, 3] + R * np.cos(y[:, 2]))
    return along_slope(hx, hz, config.walker.phi)


def walking_measures(events: np.ndarray, config: Config, n_steps: int = N_EVAL_STEPS) -> dict:
    """Speed, step periods, step length and phase lag over the last ``n_steps`` front steps.

    Speed (docs/model.md): mean velocity along the slope of the hubs' midpoint between the front
    wheel's (n+1)-th-last and last forward impacts. None where fewer than n+1 front steps exist.
    """
    out = {"speed_mps": None, "step_period_s": None, "step_period_rear_s": None,
           "step_length_m": None, "phase_lag": None}
    front = forward_steps(events, 1)
    if len(front) < n_steps + 1:
        return out
    window = front[-(n_steps + 1):]
    t = window[:, K.EV_T]
    duration = t[-1] - t[0]
    s = _hub_midpoint_along_slope(window[[0, -1]], config)
    out["speed_mps"] = float((s[1] - s[0]) / duration)
    out["step_period_s"] = float(duration / n_steps)
    feet = window[:, K.EV_FEET_AFTER_COLS][:, 2:4]
    advance = along_slope(feet[-1, 0] - feet[0, 0], feet[-1, 1] - feet[0, 1], config.walker.phi)
    out["step_length_m"] = float(advance / n_steps)
    rear_t = forward_steps(events, 0)[:, K.EV_T]
    rear_in = rear_t[(rear_t >= t[0]) & (rear_t <= t[-1])]
    if len(rear_in) >= 2:
        out["step_period_rear_s"] = float((rear_in[-1] - rear_in[0]) / (len(rear_in) - 1))
    lags = []
    for tk in t[:-1]:
        later = rear_t[rear_t >= tk]
        if len(later):
            lags.append((later[0] - tk) / out["step_period_s"])
    if lags:
        out["phase_lag"] = float(np.mean(lags))
    return out


def cost_of_transport(events: np.ndarray, config: Config,
                      n_steps: int = N_EVAL_STEPS) -> dict[str, float | None]:
    """Mechanical cost of transport and specific resistance over the evaluation window (the last
    ``n_steps`` front steps, as the speed; docs/model.md, "Actuated spine"):

    ``cot = W+ / (M g Dx)`` and ``specific_resistance = (W_gravity + W+) / (M g Dx)``, with
    M the total mass (m + m_l summed over the halves, 2 (m + m_l) for identical ones), Dx the
    hubs' midpoint's advance along the slope, W+ the positive actuator
    work and W_gravity the work gravity did (the drop of the gravitational energy) between the
    window's first and last front impacts. None where the window does not exist or Dx <= 0.
    """
    out: dict[str, float | None] = {"cot": None, "specific_resistance": None}
    front = forward_steps(events, 1)
    if len(front) < n_steps + 1:
        return out
    ends = front[[-(n_steps + 1), -1]]
    s = _hub_midpoint_along_slope(ends, config)
    dx = float(s[1] - s[0])
    if not dx > 0:
        return out
    w = config.walker
    weight_distance = w.total_mass * w.g * dx
    work = float(ends[1, K.EV_WORK_POS] - ends[0, K.EV_WORK_POS])
    v = _gravity_energy(ends, config)
    out["cot"] = work / weight_distance
    out["specific_resistance"] = (float(v[0] - v[1]) + work) / weight_distance
    return out


def _gravity_energy(rows: np.ndarray, config: Config) -> np.ndarray:
    """Gravitational energy (absolute heights, as ``_kernel.walker.energy``) after each impact [J]."""
    w = config.walker
    y = rows[:, K.EV_Y_AFTER_COLS]
    feet = rows[:, K.EV_FEET_AFTER_COLS]
    total = np.zeros(len(rows))
    for h, b in enumerate(w.bodies):
        z_hub = feet[:, 2 * h + 1] + w.R * np.cos(y[:, 2 * h])
        total += w.g * ((b.m + b.m_l) * z_hub + b.m_l * b.l_c * np.cos(y[:, 2 * h + 1]))
    return total


def poincare_states(events: np.ndarray, config: Config) -> np.ndarray:
    """Section states right after each front forward impact.

    Columns: theta_r, gamma_r, gamma_f, dtheta_r, dgamma_r, dtheta_f, dgamma_f, foot gap along the
    slope (theta_f = phi - pi/N is fixed on the section).
    """
    front = forward_steps(events, 1)
    y = front[:, K.EV_Y_AFTER_COLS]
    feet = front[:, K.EV_FEET_AFTER_COLS]
    gap = along_slope(feet[:, 2] - feet[:, 0], feet[:, 3] - feet[:, 1], config.walker.phi)
    return np.column_stack([y[:, 0], y[:, 1], y[:, 3], y[:, 4], y[:, 5], y[:, 6], y[:, 7], gap])


def gait_period(states: np.ndarray, max_period: int, tol: float,
                n_steps: int = N_EVAL_STEPS) -> int | None:
    """Smallest n <= max_period with P[k+n] = P[k] (within tol) over the evaluation window.

    The window holds the last n_steps + 1 section states, and at least max_period + 1; None when
    no n fits (multi-period, quasi-periodic or chaotic) or the run is too short.
    """
    size = max(n_steps, max_period) + 1
    if len(states) < size:
        return None
    window = states[-size:]
    for n in range(1, max_period + 1):
        if np.max(np.abs(window[n:] - window[:-n])) <= tol:
            return n
    return None


def hub_midpoint(y: np.ndarray, feet: np.ndarray, R: float) -> tuple[float, float]:
    """The hubs' midpoint (x, z) [m] of the state ``y`` on the stance feet ``feet`` (layout
    D_FEET's order), for wheels of radius ``R``."""
    hx = 0.5 * (feet[0] + R * np.sin(y[0]) + feet[2] + R * np.sin(y[2]))
    hz = 0.5 * (feet[1] + R * np.cos(y[0]) + feet[3] + R * np.cos(y[2]))
    return hx, hz


def distance(y0: np.ndarray, feet0: np.ndarray, y1: np.ndarray, feet1: np.ndarray,
             config: Config) -> float:
    """How far the hubs' midpoint went from the start (y0, feet0) to the end (y1, feet1), along
    the mean slope (cos phi, -sin phi) [m] (docs/model.md, Uneven ground: ``distance_m``)."""
    R = config.walker.R
    (x0, z0), (x1, z1) = hub_midpoint(y0, feet0, R), hub_midpoint(y1, feet1, R)
    return float(along_slope(x1 - x0, z1 - z0, config.walker.phi))

"""Linearised spine modes about the rest shape, and the spine-resonance study.

What is linearised
------------------
The walker in stance (both feet fixed) has four degrees of freedom
``q = (theta_r, gamma_r, theta_f, gamma_f)``. About the spine's rest shape (paper Eq. 22: legs
vertical, rods at phi +- alpha/2, cables at their natural lengths) we take

- the mass matrix ``M(q0)``: the two halves' 2x2 blocks of ``_kernel.half_inertia``;
- the stiffness ``K = -dQ/dq`` and damping ``C = -dQ/dqdot``: Jacobians of the generalised forces
  ``Q = M(q) qddot(q, qdot)`` by central differences (step ``FD_STEP``) of ``_kernel.mechanics``
  at ``qdot = 0`` (the velocity-squared terms drop out of a central difference there);
- the modes: the generalised eigenproblem ``K v = omega^2 M v`` (``scipy.linalg.eigh``).

The rest shape is an equilibrium of the cables (no tension) but **not** of gravity: the wheels
are inverted pendulums on their feet and the rods lean far from vertical. Gravity's part of the
stiffness is therefore left out by default (``gravity=False``): what is computed is the
oscillation of the spine *about its rest shape*, the springs against the inertia. With
``gravity=True`` its (destabilising) stiffness is added; at the defaults it moves the spine's
frequencies by under 1 % and turns the rolling mode into an unstable one (omega^2 < 0).

Two sets of degrees of freedom (``dofs``):

- ``"all"`` (default): the four DOF. One mode has zero frequency: both wheels rolling together
  with the rods parallel-translated, which stretches no cable (the walking motion itself). The
  three others are the elastic modes of the wheels *and* spine together; the lowest is the
  wheels rocking against each other through the spine.
- ``"spine"``: the rods alone, the wheel angles held at the rest shape (a 2x2 problem): the
  spine's own modes, "sway" (both rods turning the same way) and "scissor" (the X opening).

The cables' damping matrix is exactly (c / k) K (both come from the same cable directions), so
with gravity left out the damping is stiffness-proportional and each mode's damping ratio is
``zeta = (c / k) omega / 2``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .. import _kernel as K
from ..model.geometry import rest_state
from ..model.packing import pack
from ..model.params import Config, ParameterError, as_config, make_config
from ..studies.interrupts import clean_interrupts
from ..studies.sweep import run_sweep

MODE_DOFS = ("theta_r", "gamma_r", "theta_f", "gamma_f")
SPINE_INDEX = (1, 3)
FD_STEP = 1e-6  # rad, rad/s; Q is smooth in q, so the truncation error is ~1e-12 relative
# A mode whose omega^2 is below this fraction of the largest counts as the zero (rolling) mode.
ZERO_MODE_TOL = 1e-8


@dataclass(frozen=True)
class SpineModes:
    """Natural frequencies and mode shapes of the linearised walker about its rest shape."""

    config: Config
    dofs: tuple[str, ...]
    gravity: bool
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    omega2: np.ndarray  # eigenvalues of K v = w^2 M v, ascending [rad^2/s^2]
    shapes: np.ndarray  # columns, M-orthonormal eigenvectors
    stiffness_asymmetry: float  # |K - K^T| / |K|: a check that Q derives from a potential

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies [Hz]; 0 for the rolling mode, NaN for an unstable one."""
        w2 = np.where(np.abs(self.omega2) <= ZERO_MODE_TOL * np.max(np.abs(self.omega2)),
                      0.0, self.omega2)
        return np.where(w2 >= 0, np.sqrt(np.abs(w2)), np.nan) / (2 * math.pi)

    @property
    def elastic(self) -> np.ndarray:
        """Mask of the elastic modes (positive frequency; not the rolling mode)."""
        f = self.frequencies_hz
        return np.isfinite(f) & (f > 0)

    @property
    def damping_ratio(self) -> np.ndarray:
        """Modal damping ratio v^T C v / (2 omega) of each mode (exact when C is proportional to
        K, as it is without gravity); NaN for modes without a positive frequency."""
        w = 2 * math.pi * self.frequencies_hz
        c = np.einsum("ij,ik,kj->j", self.shapes, self.damping, self.shapes)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(w > 0, c / (2 * w), np.nan)

    @property
    def labels(self) -> list[str]:
        """A name for each mode from its shape."""
        out = []
        for j in range(len(self.omega2)):
            v = self.shape(j)
            f = self.frequencies_hz[j]
            if f == 0:
                out.append("rolling (no stretch)")
                continue
            if np.isnan(f):
                out.append("unstable (gravity)")
                continue
            if self.dofs == ("gamma_r", "gamma_f"):
                out.append("sway (rods turn together)" if v[0] * v[1] > 0
                           else "scissor (the X opens and closes)")
            else:
                wheels = v[0] ** 2 + v[2] ** 2
                share = wheels / max(float(np.sum(v ** 2)), 1e-300)
                kind = "wheels opposed" if v[0] * v[2] < 0 else "wheels together"
                out.append(f"{kind}, rods {'sway' if v[1] * v[3] > 0 else 'scissor'} "
                           f"({share:.0%} wheels)")
        return out

    def shape(self, j: int) -> np.ndarray:
        """Mode j's shape scaled to a largest component of +1 [rad per rad]."""
        v = self.shapes[:, j]
        i = int(np.argmax(np.abs(v)))
        return v / v[i]

    def ratios(self, step_frequency_hz: float) -> np.ndarray:
        """Natural frequency over the gait's step frequency, for each mode."""
        return self.frequencies_hz / step_frequency_hz

    def to_dict(self, step_frequency_hz: float | None = None) -> dict[str, Any]:
        out = {
            "dofs": list(self.dofs),
            "gravity": self.gravity,
            "frequencies_hz": [None if np.isnan(f) else float(f) for f in self.frequencies_hz],
            "omega2": list(map(float, self.omega2)),
            "damping_ratio": [None if np.isnan(z) else float(z) for z in self.damping_ratio],
            "labels": self.labels,
            "shapes": [dict(zip(self.dofs, map(float, self.shape(j))))
                       for j in range(len(self.omega2))],
            "stiffness_asymmetry": self.stiffness_asymmetry,
            "method": ("K v = w^2 M v about the rest shape (Eq. 22), wheels in stance; K, C by "
                       f"central differences (step {FD_STEP:g}) of the generalised forces; "
                       + ("gravity included" if self.gravity else "gravity left out")),
        }
        if step_frequency_hz is not None:
            out["step_frequency_hz"] = step_frequency_hz
            out["frequency_ratios"] = [None if np.isnan(r) else float(r)
                                       for r in self.ratios(step_frequency_hz)]
        return out


def linearise(config: Config, gravity: bool = False) -> tuple[np.ndarray, ...]:
    """(M, K, C, q0) of the 4-DOF stance walker about the rest shape (see the module doc)."""
    start = rest_state(config, rate=0.0)
    y0 = start.reduced()[0]
    p = pack(config, start)
    if not gravity:
        model = p.model.copy()
        model[K.P_G] = 0.0
        p = K.Packed(K.frozen(model), p.data)
    q0 = y0[:4].copy()

    def mass(q):
        M = np.zeros((4, 4))
        for h in range(2):
            M[2 * h:2 * h + 2, 2 * h:2 * h + 2] = K.half_inertia(q[2 * h], q[2 * h + 1], p, h)[2:, 2:]
        return M

    def force(q, qd):
        y = np.zeros(K.NY)
        y[:4] = q
        y[4:8] = qd
        return mass(q) @ np.array(K.mechanics(0.0, y, p)[0])

    zero = np.zeros(4)
    Kmat = np.zeros((4, 4))
    Cmat = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = FD_STEP
        Kmat[:, j] = -(force(q0 + e, zero) - force(q0 - e, zero)) / (2 * FD_STEP)
        Cmat[:, j] = -(force(q0, e) - force(q0, -e)) / (2 * FD_STEP)
    return mass(q0), Kmat, Cmat, q0


def spine_modes(config: Config | Mapping[str, Any] | None = None, *, dofs: str = "all",
                gravity: bool = False, **params: Any) -> SpineModes:
    """Natural frequencies and mode shapes about the rest shape (see the module doc).

    ``dofs``: ``"all"`` (wheels and rods, 4 modes) or ``"spine"`` (rods only, wheels held, 2).
    """
    from scipy.linalg import eigh

    config = as_config(config, params)
    if dofs not in ("all", "spine"):
        raise ParameterError(f"dofs must be 'all' or 'spine', got {dofs!r}")
    M, Kmat, Cmat, _ = linearise(config, gravity)
    names = MODE_DOFS
    if dofs == "spine":
        idx = np.ix_(SPINE_INDEX, SPINE_INDEX)
        M, Kmat, Cmat = M[idx], Kmat[idx], Cmat[idx]
        names = tuple(MODE_DOFS[i] for i in SPINE_INDEX)
    scale = max(float(np.max(np.abs(Kmat))), 1e-300)
    asym = float(np.max(np.abs(Kmat - Kmat.T)) / scale)
    Ks = 0.5 * (Kmat + Kmat.T)
    w2, V = eigh(Ks, M)
    return SpineModes(config, names, gravity, M, Ks, 0.5 * (Cmat + Cmat.T), w2, V, asym)


# ---- the resonance study -----------------------------------------------------------------------


def gait_grid(grid: dict[str, Sequence[float]], base: Mapping[str, Any] | None = None, *,
              workers: int | None = None, progress: bool = False) -> xr.Dataset:
    """Plain runs from the rest shape over a parameter grid (:func:`run_sweep`: its executors,
    and its handling of Ctrl-C, which raises KeyboardInterrupt and is never a result)."""
    return run_sweep(grid, dict(base or {}), workers=workers, progress=progress)


def _modes_over(alphas: np.ndarray, kappas: np.ndarray, base: Mapping[str, Any] | None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elastic mode frequencies (4 DOF, 3 modes), spine-only frequencies (2) and the elastic
    modes' damping ratios at every alpha x kappa point (NaN where the walker is invalid)."""
    f_all = np.full((len(alphas), len(kappas), 3), np.nan)
    f_spine = np.full((len(alphas), len(kappas), 2), np.nan)
    zeta = np.full((len(alphas), len(kappas), 3), np.nan)
    for i, a in enumerate(alphas):
        for j, kp in enumerate(kappas):
            try:
                config = make_config(**{**(base or {}), "alpha": float(a), "kappa": float(kp)})
            except ParameterError:
                continue
            m = spine_modes(config)
            f = m.frequencies_hz[m.elastic]
            f_all[i, j, :len(f)] = f[:3]
            zeta[i, j, :len(f)] = m.damping_ratio[m.elastic][:3]
            f_spine[i, j] = spine_modes(config, dofs="spine").frequencies_hz
    return f_all, f_spine, zeta


def resonance_study(alphas: Sequence[float], kappas: Sequence[float],
                    base: Mapping[str, Any] | None = None, *, workers: int | None = None,
                    progress: bool = False) -> xr.Dataset:
    """Speed against spine frequency over the alpha x kappa grid (paper Fig. 4).

    At each point: the plain run's speed, step period and gait period (:func:`gait_grid`), the
    four-DOF elastic modes (``mode``: 1, 2, 3, lowest first) and the spine-only modes
    (``spine_mode``: 1, 2), and their ratios to the step frequency.
    """
    ds = gait_grid({"alpha": list(alphas), "kappa": list(kappas)}, base, workers=workers,
                   progress=progress)
    alphas = ds["alpha"].values
    kappas = ds["kappa"].values
    with clean_interrupts():  # the modes call compiled code: Ctrl-C there is no SystemError
        f_all, f_spine, zeta = _modes_over(alphas, kappas, base)
    step_f = 1.0 / ds["step_period_s"].values
    out = xr.Dataset(
        {
            "speed_mps": (("alpha", "kappa"), ds["speed_mps"].values, {"units": "m/s"}),
            "step_frequency_hz": (("alpha", "kappa"), step_f, {"units": "Hz"}),
            "gait_period": (("alpha", "kappa"), ds["gait_period"].values),
            "phase_lag": (("alpha", "kappa"), ds["phase_lag"].values if "phase_lag" in ds
                          else np.full(step_f.shape, np.nan),
                          {"description": "rear impact after front impact, in step periods"}),
            "mode_frequency_hz": (("alpha", "kappa", "mode"), f_all, {"units": "Hz",
                                  "description": "elastic modes of wheels + spine (4 DOF)"}),
            "mode_damping_ratio": (("alpha", "kappa", "mode"), zeta),
            "spine_frequency_hz": (("alpha", "kappa", "spine_mode"), f_spine, {
                "units": "Hz", "description": "rods only, wheels held (sway, scissor)"}),
            "ratio": (("alpha", "kappa", "mode"), f_all / step_f[..., None],
                      {"description": "mode frequency / step frequency"}),
            "spine_ratio": (("alpha", "kappa", "spine_mode"), f_spine / step_f[..., None]),
        },
        coords={"alpha": alphas, "kappa": kappas, "mode": [1, 2, 3], "spine_mode": [1, 2]},
    )
    out.attrs["gait_source"] = "spinewalk.studies.sweep.run_sweep"
    return out


def resonance_report(study: xr.Dataset, top_fraction: float = 0.1) -> dict[str, Any]:
    """Does resonance predict the fast gaits? Statistics over the walking points of a study.

    For each mode (``mode_k`` of the wheels + spine, ``spine_k`` of the rods alone): the rank
    correlation of speed with the frequency ratio r, with |log r| (distance from 1:1 resonance)
    and with the distance of r from the nearest integer (resonance with a harmonic of the
    impacts), and of speed with the mode frequency itself (speed is step length x step
    frequency, so r is tied to speed through its denominator: compare the two), the ratios of
    the fastest ``top_fraction`` of gaits, and the mean speed in bins of r.
    """
    from scipy.stats import spearmanr

    speed = study["speed_mps"].values.ravel()
    ok = np.isfinite(speed)
    out: dict[str, Any] = {"n_walking": int(ok.sum()), "n_points": int(speed.size),
                           "speed_min_mps": float(np.nanmin(speed)) if ok.any() else None,
                           "speed_max_mps": float(np.nanmax(speed)) if ok.any() else None}
    if ok.sum() < 3:
        out["note"] = "too few walking points for rank correlations"
        return out
    fastest = speed[ok] >= np.quantile(speed[ok], 1 - top_fraction)
    modes: dict[str, Any] = {}
    columns = [(f"mode_{k}", study["ratio"].sel(mode=k), study["mode_frequency_hz"].sel(mode=k))
               for k in study["mode"].values]
    columns += [(f"spine_{k}", study["spine_ratio"].sel(spine_mode=k),
                 study["spine_frequency_hz"].sel(spine_mode=k))
                for k in study["spine_mode"].values]
    for name, ratio, freq in columns:
        r = ratio.values.ravel()[ok]
        f = freq.values.ravel()[ok]
        good = np.isfinite(r)
        if good.sum() < 3:
            continue
        s, r, f, top = speed[ok][good], r[good], f[good], fastest[good]
        edges = np.arange(math.floor(r.min() * 4) / 4, r.max() + 0.25, 0.25)
        bins = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            m = (r >= lo) & (r < hi)
            if m.any():
                bins.append({"ratio_from": float(lo), "ratio_to": float(hi), "n": int(m.sum()),
                             "mean_speed_mps": float(s[m].mean()),
                             "max_speed_mps": float(s[m].max())})
        modes[name] = {
            "ratio_range": [float(r.min()), float(r.max())],
            "spearman_speed_ratio": float(spearmanr(s, r).statistic),
            "spearman_speed_abs_log_ratio": float(spearmanr(s, np.abs(np.log(r))).statistic),
            "spearman_speed_integer_distance": float(
                spearmanr(s, np.abs(r - np.round(r))).statistic),
            "spearman_speed_frequency": float(spearmanr(s, f).statistic),
            "fastest_ratio_range": [float(r[top].min()), float(r[top].max())],
            "fastest_mean_ratio": float(r[top].mean()),
            "others_mean_ratio": float(r[~top].mean()),
            "ratio_at_fastest": float(r[np.argmax(s)]),
            "bins": bins,
        }
    out["modes"] = modes
    i = int(np.nanargmax(study["speed_mps"].values))
    ia, ik = np.unravel_index(i, study["speed_mps"].shape)
    out["fastest"] = {"alpha": float(study["alpha"][ia]), "kappa": float(study["kappa"][ik]),
                      "speed_mps": float(study["speed_mps"].values[ia, ik]),
                      "step_frequency_hz": float(study["step_frequency_hz"].values[ia, ik])}
    return out

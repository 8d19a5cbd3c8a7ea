"""Checks of written files shared by the tests: what is in a PNG or a GIF, not just that it exists."""

from __future__ import annotations

import os

import numpy as np
from PIL import Image


def png_size(figsize_in: tuple[float, float], dpi: float) -> tuple[int, int]:
    """Pixel size matplotlib writes for a figure of this size at this dpi (no tight bbox)."""
    return round(figsize_in[0] * dpi), round(figsize_in[1] * dpi)


def assert_png(path, size_px: tuple[int, int] | None = None, min_ink: float = 0.02) -> np.ndarray:
    """``path`` is a PNG (of ``size_px`` = (width, height) when given) with something drawn on it:
    at least ``min_ink`` of its pixels are clearly darker than the white background. Returns
    the RGB pixels."""
    with Image.open(path) as im:
        assert im.format == "PNG", f"{path} is {im.format}, not PNG"
        if size_px is not None:
            assert im.size == size_px, f"{path} is {im.size} px, expected {size_px}"
        rgb = np.asarray(im.convert("RGB"), dtype=float)
    ink = float(np.mean(np.any(rgb < 200, axis=2)))
    assert ink > min_ink, f"{path} is almost blank ({ink:.3%} of its pixels drawn)"
    return rgb


def gif_frames(path) -> tuple[int, tuple[int, int]]:
    """(number of frames, (width, height)) of a GIF, checking that its frames differ."""
    with Image.open(path) as im:
        assert im.format == "GIF"
        n, size = im.n_frames, im.size
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(n - 1)
        last = np.asarray(im.convert("RGB"))
    assert not np.array_equal(first, last), f"{path}: the walker does not move"
    return n, size


def assert_driven_balance_closes(traj, tol: float) -> None:
    """E(t) - E(0) + impact losses + damping losses - W_net = 0 (docs/model.md, Actuated spine)
    to ``tol`` of E(0) at the end (the summary) and at every time-series sample, while the
    actuators do work that would break it by far more (1000 tol) if it were left out."""
    s = traj.summary()
    assert s["actuator_work_J"] > 0.05 and s["actuator_work_J"] >= s["actuator_net_work_J"]
    assert abs(s["energy_residual_rel"]) < tol
    ts = traj.timeseries
    e = ts["total_energy"].values
    residual = (e - e[0] + ts["impact_loss"].values + ts["damping_loss"].values
                - ts["actuator_net_work"].values)
    assert np.max(np.abs(residual)) / abs(e[0]) < tol
    assert np.max(np.abs(ts["actuator_net_work"].values)) / abs(e[0]) > 1e3 * tol


def assert_work_integrates_power(traj, power: np.ndarray, least: float, tight: float) -> None:
    """The kernel's W+ and W_net time series against an independent quadrature of ``power``
    (samples x actuators, from a time series of an odd number of samples): over each interval of
    every other sample free of impacts, the trapezoid rule on the fine samples ("fine") against
    the rule on the coarse ones ("coarse"). The kernel's work must lie within their difference
    (the trapezoid's O(h^2) error: fine is about a third of that change away from the exact
    integral), that difference must be below ``tight`` of the work (the bound is tight), and the
    work over the compared intervals must exceed ``least`` [J]. The last samples are the summary's
    actuator_work_J and actuator_net_work_J."""
    ts = traj.timeseries
    t = ts["time"].values
    assert len(t) % 2 == 1
    impacts = traj.events["time"].values
    lo, hi = t[:-2:2], t[2::2]
    smooth = ~np.any((impacts[None, :] > lo[:, None]) & (impacts[None, :] <= hi[:, None]), axis=1)
    assert smooth.sum() > 0.95 * len(lo) and len(impacts) > 5
    for integrand, kernel in ((np.maximum(power, 0).sum(axis=1), ts["actuator_work"].values),
                              (power.sum(axis=1), ts["actuator_net_work"].values)):
        a, m, b = integrand[:-2:2], integrand[1:-1:2], integrand[2::2]
        h = hi - lo
        fine = (0.25 * h * (a + 2 * m + b))[smooth].sum()
        coarse = (0.5 * h * (a + b))[smooth].sum()
        integrated = (kernel[2::2] - kernel[:-2:2])[smooth].sum()
        assert abs(integrated) > least
        assert abs(integrated - fine) <= abs(fine - coarse), (integrated, fine, coarse)
        assert abs(fine - coarse) < tight * abs(integrated)
    s = traj.summary()
    assert ts["actuator_work"].values[-1] == s["actuator_work_J"]
    assert ts["actuator_net_work"].values[-1] == s["actuator_net_work_J"]


#: How much tighter (rtol and atol) the reference map is that measures the map's own error at
#: the finite-difference points: DOP853's global error is proportional to its tolerance, so a map
#: 1000 times tighter is ~1000 times closer to the exact one, and the difference is the error.
TIGHTER_REFERENCE = 1000.0


def fd_jacobian_bound(rmap, z, J, h, jacobian_error=0.0):
    """(diff, bound): diff = max abs(J - FD(h)) of a Jacobian ``J`` of the return map ``rmap`` at
    ``z`` against its central differences FD(h) (``gait.map_jacobian``), and the bound that diff
    must respect if J is right, argued from the integrator's tolerances.

    The computed map is P + e, with e the integration error, |e| <= delta at the points the
    differences use. FD(h) = J + T(h) + N(h): the truncation T(h) ~ h^2 (T(2h) = 4 T(h)) and the
    noise |N(h)| <= delta / h. So FD(h) - FD(2h) = -3 T(h) + N(h) - N(2h) gives
    |T(h)| <= (|FD(h) - FD(2h)| + 1.5 delta / h) / 3, and
    |J - FD(h)| <= |T(h)| + delta / h + jacobian_error
               <= |FD(h) - FD(2h)| / 3 + 1.5 delta / h + jacobian_error.
    The bound returned takes the whole |FD(h) - FD(2h)| (three times the truncation estimate: room
    for the h^4 terms) and measures delta at every point used, as the largest difference between
    the map and the same map at tolerances ``TIGHTER_REFERENCE`` times tighter. Integrator noise
    differs from CPU to CPU (libm, fused multiply-adds); the bound follows it, where a bare
    abs(FD(h) - FD(2h)) stops holding once the noise term dominates (small h)."""
    from spinewalk.analysis import gait

    r = rmap.base_config.run
    tight = gait.ReturnMap(rmap.base_config.replace(rtol=r.rtol / TIGHTER_REFERENCE,
                                                    atol=r.atol / TIGHTER_REFERENCE),
                           rmap.gap, rmap.period)
    z = np.asarray(z, dtype=float)
    fd = {}
    delta = 0.0
    for step in (h, 2 * h):
        cols = []
        for j, hj in enumerate(gait.fd_steps(z, step)):
            e = np.zeros_like(z)
            e[j] = hj
            plus, minus = rmap(z + e), rmap(z - e)
            delta = max(delta, float(np.max(np.abs(plus - tight(z + e)))),
                        float(np.max(np.abs(minus - tight(z - e)))))
            cols.append((plus - minus) / (2 * hj))
        fd[step] = np.column_stack(cols)
    diff = float(np.max(np.abs(J - fd[h])))
    truncation = float(np.max(np.abs(fd[h] - fd[2 * h])))
    return diff, truncation + 1.5 * delta / h + jacobian_error


def assert_driven_cycle_jacobian_is_exact(config, passive=None):
    """The limit cycle of a driven ``config``: its variational Jacobian agrees with central
    differences within their own error (:func:`fd_jacobian_bound`, at h = 1e-4 where the h^2
    truncation dominates the integrator noise, and at the default step), and differs from the
    passive cycle's (of ``passive``, default the paper's walker) by far more than that (the drive
    really changes the cycle). Returns the cycle."""
    from spinewalk.analysis import gait
    from spinewalk.model.params import make_config

    c = gait.limit_cycle(config)
    rmap = gait.ReturnMap(c.config, c.gap_m)
    assert rmap.config.actuation.t_ramp == 0.0
    bounds = []
    for h in (1e-4, gait.FD_STEP):
        diff, bound = fd_jacobian_bound(rmap, c.fixed_point, c.jacobian, h, c.jacobian_error)
        assert diff <= bound, (h, diff, bound)
        bounds.append(bound)
    # The check has teeth: the drive changes the Jacobian by far more than the tightest bound.
    passive = gait.limit_cycle(make_config(t_end=config.run.t_end) if passive is None else passive)
    assert np.max(np.abs(c.jacobian - passive.jacobian)) > 1e3 * min(bounds)
    return c


FUZZ_SCALE = int(os.environ.get("SPINEWALK_FUZZ_SCALE", "1"))  # SPINEWALK_FUZZ_SCALE=10: 10x


def budget(examples: int) -> int:
    """The inputs a fuzz test tries: its stated budget, times SPINEWALK_FUZZ_SCALE."""
    return examples * FUZZ_SCALE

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


def assert_driven_cycle_jacobian_is_exact(config):
    """The limit cycle of a driven ``config``: its variational Jacobian agrees with central
    differences within their own error (FD at h against 2h), and differs from the passive
    cycle's by far more than that (the drive really changes the cycle). Returns the cycle."""
    from spinewalk.analysis import gait
    from spinewalk.model.params import make_config

    c = gait.limit_cycle(config)
    rmap = gait.ReturnMap(c.config, c.gap_m)
    assert rmap.config.actuation.t_ramp == 0.0
    Jh = gait.map_jacobian(rmap, c.fixed_point, gait.FD_STEP)
    J2h = gait.map_jacobian(rmap, c.fixed_point, 2 * gait.FD_STEP)
    diff, fd_err = float(np.max(np.abs(c.jacobian - Jh))), float(np.max(np.abs(Jh - J2h)))
    assert diff <= fd_err and diff < 1e-6, (diff, fd_err)
    passive = gait.limit_cycle(make_config(t_end=config.run.t_end))
    assert np.max(np.abs(c.jacobian - passive.jacobian)) > 1e3 * fd_err
    return c


FUZZ_SCALE = int(os.environ.get("SPINEWALK_FUZZ_SCALE", "1"))  # SPINEWALK_FUZZ_SCALE=10: 10x


def budget(examples: int) -> int:
    """The inputs a fuzz test tries: its stated budget, times SPINEWALK_FUZZ_SCALE."""
    return examples * FUZZ_SCALE

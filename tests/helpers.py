"""Checks of written files shared by the tests: what is in a PNG or a GIF, not just that it exists."""

from __future__ import annotations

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

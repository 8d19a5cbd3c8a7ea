"""Rest shape (paper Eq. 22-23, docs/model.md Spine): cable lengths and zero tension at t = 0."""

import math

import numpy as np
import pytest

import spinewalk as sw
from spinewalk.model import dynamics, geometry


@pytest.mark.numerics
@pytest.mark.parametrize("alpha, kappa, a", [(150, 0.8, 0.0), (120, 0.6, 0.0), (95, 0.3, 0.2),
                                             (170, 0.9, 1.0)])
def test_rest_shape_cable_lengths(alpha, kappa, a):
    """The cable lengths measured on the Eq. 22 start, and natural_lengths, are docs/model.md's triangle
    formulas (Spine geometry), for four shapes including a > 0: to 1e-13, rounding."""
    cfg = sw.make_config(alpha=alpha, kappa=kappa, a=a)
    L, d, al = cfg.walker.L, cfg.d, math.radians(alpha)
    expected = [2 * (L - d) * math.sin(al / 2),
                math.sqrt((L - d) ** 2 + (d - a) ** 2 + 2 * (L - d) * (d - a) * math.cos(al)),
                2 * (d - a) * math.sin(al / 2)]
    expected.append(expected[1])
    start = sw.rest_state(cfg)
    # The lengths measured on the Eq. 22 geometry are docs/model.md's formulas (to rounding).
    np.testing.assert_allclose(geometry.cable_lengths(start, cfg), expected, rtol=1e-13)
    np.testing.assert_allclose(sw.natural_lengths(cfg), expected, rtol=1e-13)


@pytest.mark.numerics
def test_rods_cross_at_d_in_rest_shape():
    """In the rest shape (Eq. 23) both rods pass through the same point at distance d = kappa L
    from their hubs."""
    cfg = sw.make_config(alpha=140, kappa=0.55)
    start = sw.rest_state(cfg)
    x_rear = geometry.rod_point(start, cfg, 0, cfg.d)
    x_front = geometry.rod_point(start, cfg, 1, cfg.d)
    np.testing.assert_allclose(x_rear, x_front, atol=1e-14)


@pytest.mark.numerics
def test_feet_on_ground_and_rods_symmetric_about_slope_normal():
    """Eq. 22 puts both feet on the ground line and the rods symmetric about the slope normal."""
    cfg = sw.make_config(phi=0.07, alpha=130)
    q = sw.rest_state(cfg).q
    phi = cfg.walker.phi
    assert abs(q[4] * math.sin(phi) + q[5] * math.cos(phi)) < 1e-15
    assert q[3] - phi == pytest.approx(-(q[7] - phi), abs=1e-15)


@pytest.mark.numerics
def test_zero_tension_at_start(default_run):
    """The natural lengths are the rest shape's lengths, and both hubs move alike at t = 0: no cable
    is stretched or stretching, so every tension (Eq. 14) and the elastic energy are zero."""
    cfg = default_run.config
    start = sw.rest_state(cfg)
    # Both hubs move alike at t = 0, so no cable stretches or stretches at a rate: F = 0.
    assert np.max(np.abs(dynamics.cable_tensions(start, cfg))) < 1e-12
    assert np.max(np.abs(default_run.timeseries["tension"].isel(time=0).values)) < 1e-12
    assert dynamics.energy(start, cfg)["elastic"] < 1e-25

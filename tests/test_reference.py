"""Cross-check against bench/scipy_reference.py, an independent plain-scipy implementation of
docs/model.md written without this package's code (its own derivation, solve_ivp's DOP853 and events).
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import spinewalk as sw

_path = Path(__file__).resolve().parents[1] / "bench" / "scipy_reference.py"
_spec = importlib.util.spec_from_file_location("scipy_reference", _path)
reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference)


@pytest.mark.numerics
@pytest.mark.slow
@pytest.mark.parametrize("alpha, kappa, extra", [(150, 0.8, {}), (120, 0.6, {"k": 200.0}),
                                                 (100, 0.3, {"c": 1.0, "m_l": 0.2})])
def test_touchdown_times_agree_with_independent_scipy_model(alpha, kappa, extra):
    """Touchdown times agree with the independent plain-scipy model (its own derivation of
    docs/model.md) to 1e-7 s over 5 s, for three spines."""
    t_end = 5.0
    ours = sw.simulate(alpha=alpha, kappa=kappa, t_end=t_end, output_rate=0, **extra)
    ref = reference.simulate_scipy(alpha_deg=alpha, kappa=kappa, t_end=t_end, **extra)
    assert ref["outcome"] == ours.outcome.value
    ev = ours.events
    front = ev["time"].values[(ev["wheel"].values == "front") & (ev["direction"].values == 1)]
    rear = ev["time"].values[(ev["wheel"].values == "rear") & (ev["direction"].values == 1)]
    assert len(front) == len(ref["front_impacts"]) and len(rear) == len(ref["rear_impacts"])
    # Both integrate at rtol = atol = 1e-10: touchdown times agree far inside 1 ms.
    np.testing.assert_allclose(front, ref["front_impacts"], atol=1e-7)
    np.testing.assert_allclose(rear, ref["rear_impacts"], atol=1e-7)


@pytest.mark.numerics
def test_collapse_time_agrees_with_independent_scipy_model():
    """A soft spine (k = 20 N/m) collapses at the same time in the independent scipy model (1e-7 s)."""
    ours = sw.simulate(k=20, output_rate=0)
    ref = reference.simulate_scipy(k=20.0)
    assert ours.outcome.value == ref["outcome"] == "collapsed"
    assert ours.t_final == pytest.approx(ref["t_final"], abs=1e-7)

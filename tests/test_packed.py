"""The kernels' packed arrays: an immutable model vector apart from the run state (MuJoCo's
mjModel / mjData), and the along-slope projection shared by the measures."""

from __future__ import annotations

import math

import numpy as np
import pytest

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.model.geometry import along_slope
from spinewalk.model.packing import pack
from spinewalk.simulate import run_kernel


def test_the_model_vector_is_read_only_and_the_data_holds_the_feet():
    """pack(config, state): the model vector cannot be written (a kernel or caller that tries
    fails), and the run-state array holds the state's stance feet and zeroed step times."""
    cfg = sw.make_config(k=200)
    start = sw.rest_state(cfg)
    p = pack(cfg, start)
    assert p.model.shape == (K.P_SIZE,) and p.data.shape == (K.D_SIZE,)
    assert p.model[K.P_K] == 200 and p.model[K.P_R] == cfg.walker.R
    with pytest.raises(ValueError):
        p.model[K.P_K] = 1.0
    feet = start.reduced()[1]
    np.testing.assert_array_equal(p.data[K.D_FEET:K.D_FEET + 4], feet)
    assert np.all(p.data[K.D_LAST_STEP:K.D_LAST_STEP + 2] == 0)


def test_a_run_leaves_the_packed_arrays_it_was_given_unchanged():
    """The run loop works on its own copy of the run state: after 4 s of walking (17 resets,
    each moving a foot) the caller's data still holds the start's feet."""
    cfg = sw.make_config(t_end=4, output_rate=0)
    start = sw.rest_state(cfg)
    p = pack(cfg, start)
    before = p.data.copy()
    raw = run_kernel(cfg, start)
    assert len(raw.events) > 10
    np.testing.assert_array_equal(p.data, before)
    # ... while the returned final run state has moved on: the feet advanced downhill.
    assert raw.data_final[K.D_FEET + 2] > before[K.D_FEET + 2] + 1.0
    assert raw.data_final[K.D_LAST_STEP + 1] > 3.0


@pytest.mark.numerics
def test_along_slope_is_the_downhill_component():
    """A displacement s along the slope's downhill direction (cos phi, -sin phi) projects to s,
    one along the slope normal (sin phi, cos phi) to 0, on floats and arrays alike."""
    phi = 0.1
    s = np.array([0.0, 0.3, -2.0])
    np.testing.assert_allclose(along_slope(s * math.cos(phi), -s * math.sin(phi), phi), s,
                               atol=1e-15)
    assert abs(along_slope(math.sin(phi), math.cos(phi), phi)) < 1e-16


def test_event_column_slices_cover_the_record():
    """The named slices of the event record cover its state and feet columns exactly, without
    overlap, and the record's scalar columns lie outside them."""
    cols = [K.EV_Y_BEFORE_COLS, K.EV_Y_AFTER_COLS, K.EV_FEET_BEFORE_COLS, K.EV_FEET_AFTER_COLS]
    covered = np.concatenate([np.arange(K.EV_COLS)[c] for c in cols])
    assert len(covered) == 2 * K.NY + 8 and len(set(covered)) == len(covered)
    scalars = {K.EV_T, K.EV_WHEEL, K.EV_DIR, K.EV_KE_LOSS, K.EV_OLD_FOOT_VN, K.EV_IMPULSE_N,
               K.EV_IMPULSE_T, K.EV_WORK_POS, K.EV_WORK_NET}
    assert not scalars & set(covered) and len(scalars) + len(covered) == K.EV_COLS

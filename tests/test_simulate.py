"""simulate(): outcomes with their times and causes, tolerances, restarts, lift-off."""

import math

import numpy as np
import pytest

import spinewalk as sw
from spinewalk import Cause, Outcome
from spinewalk.model.impact import backward_touchdown, rod_clearance, spine_crossing


@pytest.mark.numerics
def test_default_run_walks_period_one(default_run):
    """The paper's default run walks a period-1 gait; the foot-line facts hold: both wheels step
    equally often, each step is 2 R sin(pi/N), and speed = step length / step period."""
    s = default_run.summary()
    assert default_run.outcome is Outcome.WALKING and s["outcome"] == "walking"
    assert s["t_end_s"] == 40.0
    assert s["gait_period"] == 1
    # Both wheels step equally often (the foot gap is conserved) and each step is 2 R sin(pi/N).
    assert abs(s["n_steps_front"] - s["n_steps_rear"]) <= 1
    assert s["step_length_m"] == pytest.approx(default_run.config.walker.step_length, rel=1e-12)
    assert s["speed_mps"] == pytest.approx(s["step_length_m"] / s["step_period_s"], rel=1e-3)
    assert s["min_normal_force_N"] > 0 and s["lift_off_time_s"] is None
    assert set(s) >= {"outcome", "t_end_s", "speed_mps", "step_period_s", "step_length_m",
                      "gait_period", "n_steps_front", "n_steps_rear", "energy_residual_rel",
                      "min_normal_force_N", "impact_loss_J", "damping_loss_J"}


@pytest.mark.numerics
def test_halving_tolerances_moves_speed_less_than_claimed(default_run):
    """At rtol = atol = 1e-10 the speed is claimed good to 1e-9 m/s (measured: 7e-12)."""
    base = default_run.summary()
    run = default_run.config.run
    finer = sw.simulate(rtol=run.rtol / 2, atol=run.atol / 2, output_rate=0).summary()
    assert abs(finer["speed_mps"] - base["speed_mps"]) < 1e-9
    assert abs(finer["step_period_s"] - base["step_period_s"]) < 1e-9
    assert finer["n_steps_front"] == base["n_steps_front"]


@pytest.mark.numerics
def test_restart_from_an_event_state_continues_the_same_run():
    """The hybrid flow is a semigroup: restarting from a recorded post-impact state gives the
    same later touchdown times (to 1e-8 s, the integrator's accuracy over 6 s)."""
    full = sw.simulate(t_end=6, output_rate=0)
    ev = full.events
    k = 7
    t_k = float(ev["time"][k])
    row = ev["state_after"].values[k]
    rest = sw.simulate(state=sw.State(row[:8], row[8:]), t_end=6 - t_k, output_rate=0)
    later = ev["time"].values[k + 1:]
    n = min(len(later), rest.events.sizes["event"])
    assert n > 10
    np.testing.assert_allclose(rest.events["time"].values[:n] + t_k, later[:n], atol=1e-8)


@pytest.mark.numerics
def test_collapse_time_and_cause():
    """A collapse is located where a collapse guard is zero: at the reported time the rods' crossing
    sits at a rod's end (guard = 0 to 1e-9, none beyond it)."""
    traj = sw.simulate(alpha=170, kappa=0.9, output_rate=0)
    assert traj.outcome is Outcome.COLLAPSED
    assert traj.cause in (Cause.COLLAPSE_REAR_HIGH, Cause.COLLAPSE_FRONT_HIGH)
    assert 0 < traj.t_final < 1
    # At the reported time the crossing sits exactly at a rod's end: a collapse guard is 0.
    g = spine_crossing(traj.final_state, traj.config)
    assert np.min(np.abs(g)) < 1e-9 and np.all(g > -1e-9)


@pytest.mark.numerics
def test_stall_is_a_backward_touchdown_on_a_shallow_slope():
    """On a shallow slope the walker rolls back: the run ends at a backward touchdown, located where
    that wheel's leg angle is phi - pi/N (to 1e-10 rad)."""
    traj = sw.simulate(phi=0.02, output_rate=0)
    assert traj.outcome is Outcome.STALLED
    assert traj.cause in (Cause.BACK_REAR, Cause.BACK_FRONT)
    wheel = 0 if traj.cause is Cause.BACK_REAR else 1
    ev = traj.events.isel(event=-1)
    assert int(ev["direction"]) == -1 and str(ev["wheel"].values) == ("rear", "front")[wheel]
    row = ev["state_before"].values
    assert abs(backward_touchdown(sw.State(row[:8], row[8:]), traj.config, wheel)) < 1e-10


@pytest.mark.numerics
def test_stall_timeout_when_no_forward_step():
    """A walker started at rest on level ground never steps forward, so the stall guard ends the run
    at exactly stall_time (a clock guard, located to 1e-9 s)."""
    # Held still on a flat slope with a spring-loaded spine, nothing steps forward.
    cfg = sw.make_config(phi=0.0, stall_time=0.5, t_end=3)
    start = sw.rest_state(cfg, rate=0.0)
    traj = sw.simulate(cfg, state=start, output_rate=0)
    assert traj.outcome is Outcome.STALLED
    assert traj.cause in (Cause.STALL_REAR, Cause.STALL_FRONT)
    assert traj.t_final == pytest.approx(0.5, abs=1e-9)


def _forward_step_times(traj, wheel: str):
    ev = traj.events
    forward = (ev["direction"].values == 1) & (ev["wheel"].values == wheel)
    return ev["time"].values[forward]


@pytest.mark.numerics
def test_stall_speed_ends_a_decaying_walk_at_its_first_slow_step():
    """On level ground nothing pays for the impact losses, so the wheels' steps take longer and
    longer until one rolls back. With stall_speed v a step's mean speed is below v as soon as it
    has lasted step_length / v (a hub moves one chord 2 R sin(pi/N) per step), so the run ends
    then, on the first wheel whose step outlasts it, as a clock guard located to 1e-9 s."""
    free = sw.simulate(phi=0.0, output_rate=0)
    assert free.cause in (Cause.BACK_REAR, Cause.BACK_FRONT)
    v = 0.6  # m/s: between the mean speeds of the second and third steps (0.77, 0.51 m/s)
    limit = free.config.walker.step_length / v
    ends = {}
    for wheel, cause in (("rear", Cause.SLOW_REAR), ("front", Cause.SLOW_FRONT)):
        starts = np.r_[0.0, _forward_step_times(free, wheel)]
        durations = np.diff(starts)
        assert np.all(np.diff(durations[1:]) > 0)  # the full steps slow down: the speed decays
        first_slow = int(np.argmax(durations > limit))
        assert durations[first_slow] > limit
        ends[cause] = starts[first_slow] + limit
    cause, t_stop = min(ends.items(), key=lambda kv: kv[1])
    slow = sw.simulate(phi=0.0, output_rate=0, stall_speed=v)
    assert slow.outcome is Outcome.STALLED and slow.cause is cause
    assert slow.t_final == pytest.approx(t_stop, abs=1e-9)
    assert slow.t_final < free.t_final


@pytest.mark.numerics
def test_stall_speed_off_or_never_reached_changes_nothing():
    """stall_speed = 0 (the default) is off; a threshold no step falls under arms a guard that
    never fires and leaves the run the same to the last bit."""
    plain = sw.simulate(t_end=5, output_rate=50)
    armed = sw.simulate(t_end=5, output_rate=50, stall_speed=1e-6)
    assert armed.outcome is plain.outcome and armed.cause is plain.cause
    assert np.array_equal(armed.raw.out_y, plain.raw.out_y)
    assert np.array_equal(armed.raw.events, plain.raw.events)


@pytest.mark.numerics
def test_lift_off_reported_and_optionally_terminal():
    """On a steep slope a normal force turns negative: the first time is reported while the run goes
    on, and stop_on_lift_off ends the run at that same time, where the normal force is 0."""
    going_on = sw.simulate(phi=0.3, t_end=3, output_rate=0)
    s = going_on.summary()
    assert s["outcome"] == "walking" and s["min_normal_force_N"] < 0
    t_lift = s["lift_off_time_s"]
    stopped = sw.simulate(phi=0.3, t_end=3, output_rate=0, stop_on_lift_off=True)
    assert stopped.outcome is Outcome.LIFTED_OFF
    assert stopped.t_final == pytest.approx(t_lift, abs=1e-9)
    assert abs(stopped.min_normal_force) < 1e-6  # located where the normal force is 0


def test_fall_detected_at_start():
    """A start with a rod's top under the ground line (independently checked by rod_clearance < 0)
    ends at once as fell."""
    # A start whose front rod's top is under the ground line ends at once as "fell".
    cfg = sw.make_config(alpha=178, kappa=0.05, phi=0.1)
    start = sw.rest_state(cfg)
    q = start.q.copy()
    q[7] = -math.pi / 2 - 0.6
    tilted = sw.State(q, start.qdot)
    assert rod_clearance(tilted, cfg, 1) < 0
    traj = sw.simulate(cfg, state=tilted, output_rate=0)
    assert traj.outcome is Outcome.FELL and traj.t_final == 0.0
    assert traj.cause is Cause.FALL_FRONT


def test_bad_start_states_are_refused():
    """Start states that break the model's assumptions (foot off the ground, moving feet, leg out of
    its stance range, wrong sizes, NaN, Eq. 22 off its slope range) are refused with a clear error."""
    cfg = sw.make_config()
    good = sw.rest_state(cfg)
    q = good.q.copy()
    q[5] += 0.1  # front foot above the ground
    with pytest.raises(sw.ParameterError, match="front foot"):
        sw.simulate(cfg, state=sw.State(q, good.qdot))
    qd = good.qdot.copy()
    qd[0] = 0.5
    with pytest.raises(sw.ParameterError, match="at rest"):
        sw.simulate(cfg, state=sw.State(good.q, qd))
    q = good.q.copy()
    q[2] = 1.0
    with pytest.raises(sw.ParameterError, match="stance range"):
        sw.simulate(cfg, state=sw.State(q, good.qdot))
    with pytest.raises(sw.ParameterError, match="8 coordinates"):
        sw.State(np.zeros(7), np.zeros(8))
    with pytest.raises(sw.ParameterError, match="finite"):
        sw.State(np.full(8, np.nan), np.zeros(8))
    with pytest.raises(sw.ParameterError, match="Eq. 22"):
        sw.simulate(phi=0.5)


def test_timeseries_has_units_and_consistent_shapes(default_run):
    """The time series has one sample per 1/output_rate, units on its variables, and the rigid
    kinematics hub = foot + R (sin theta, cos theta) at every sample."""
    ts = default_run.timeseries
    assert ts.sizes["time"] == 40 * 200 + 1
    assert ts["tension"].attrs["units"] == "N" and ts["theta"].attrs["units"] == "rad"
    assert list(ts["cable"].values) == ["top", "front_side", "bottom", "rear_side"]
    # Hub = foot + R (sin theta, cos theta) at every sample.
    R = default_run.config.walker.R
    np.testing.assert_allclose(ts["hub_x"], ts["foot_x"] + R * np.sin(ts["theta"]), atol=1e-12)
    # Normal forces stay positive throughout this gait.
    assert float(ts["normal_force"].min()) > 0

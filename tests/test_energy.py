"""Energy: conservation without damping or impacts, and the energy balance of a full run."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import spinewalk as sw


@pytest.mark.numerics
def test_energy_conserved_without_damping_before_first_impact():
    """With c = 0 and no impact the system is conservative (Lagrangian, no dissipation): the total
    energy stays within 1e-9 of E(0) while energy really moves between its forms."""
    # The first touchdown of the default start comes at t = 0.21 s; stop before it.
    traj = sw.simulate(c=0, t_end=0.2, output_rate=2000)
    assert traj.n_steps(0) == traj.n_steps(1) == 0
    e = traj.timeseries["total_energy"].values
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-9
    # Energy really moves between its forms (the check is not trivially true).
    assert np.ptp(traj.timeseries["elastic_energy"].values) > 1e-3


@pytest.mark.numerics
def test_default_run_energy_balance(default_run):
    """E(t) - E(0) + impact losses + damping losses = 0: the energy balance of the default 40 s run
    closes to 1e-8 of E(0), at the end and at every sample."""
    s = default_run.summary()
    assert s["n_steps_front"] > 80
    assert abs(s["energy_residual_rel"]) < 1e-8
    # The balance holds at every sample, not just at the end: E(t) - E(0) + losses(t) = 0.
    ts = default_run.timeseries
    residual = ts["total_energy"] - ts["total_energy"][0] + ts["impact_loss"] + ts["damping_loss"]
    assert float(np.max(np.abs(residual))) / abs(float(ts["total_energy"][0])) < 1e-8


# Linear cables are smooth between impacts; tension-only cables switch laws at located guards and
# follow one locked law between them (docs/model.md, "Tension-only cables: locked laws"), so every
# step integrates a smooth right-hand side and the balance closes to the integrator's accuracy
# for both (the worst of 59 passive tension-only 40 s runs in bench/energy_scan.py: 2.3e-9).
BALANCE_TOL = {"linear": 1e-8, "tension_only": 1e-8}


@settings(max_examples=15, deadline=None, derandomize=True)
@given(alpha=st.floats(60, 175), kappa=st.floats(0.1, 0.95), k=st.floats(50, 3000),
       c=st.floats(0, 20), cable=st.sampled_from(["linear", "tension_only"]))
def test_energy_balance_closes_for_any_spine(alpha, kappa, k, c, cable):
    """The energy balance closes to 1e-8 of E(0) for random spines, with linear and with
    tension-only cables."""
    traj = sw.simulate(alpha=alpha, kappa=kappa, k=k, c=c, cable=cable, t_end=2.0,
                       output_rate=0)
    assert abs(traj.summary()["energy_residual_rel"]) < BALANCE_TOL[cable]


def test_tension_only_cables_never_push():
    """Tension-only cables never push (tension >= 0 at every sample) and do pull."""
    traj = sw.simulate(cable="tension_only", alpha=120, kappa=0.3, t_end=3.0)
    tension = traj.timeseries["tension"].values
    assert tension.min() >= 0.0
    assert tension.max() > 1.0  # and they do pull


@pytest.mark.numerics
def test_a_long_tension_only_walk_closes_its_energy_balance():
    """A 40 s walk with tension-only cables (alpha 120, kappa 0.5: 370 changes between zero and
    nonzero tension at 10 kHz sampling, over 92 front steps) closes its balance to 1e-8 of E(0),
    as a linear run does. Before the laws were locked between
    switches it closed to 5.7e-7 (each step over a switch mixed both laws in its stages); the
    alarmed-step scan also matters here: the driven run below located the later of two roots of
    one long step without it (1.1e-6)."""
    walk = sw.simulate(alpha=120, kappa=0.5, cable="tension_only", output_rate=0)
    assert walk.outcome == sw.Outcome.WALKING
    assert abs(walk.energy_balance["residual_rel"]) < 1e-8
    driven = sw.simulate(alpha=143.7197, kappa=0.1567, k=616.818, c=4.8223, N=9,
                         cable="tension_only", controller="phase", t_ramp=0.3779,
                         A_top=0.0083, psi_top=4.5528, A_front=-0.0196, psi_front=1.9109,
                         A_bottom=0.0226, psi_bottom=0.7551, A_rear=0.0272, psi_rear=2.6841,
                         output_rate=0)
    assert abs(driven.energy_balance["residual_rel"]) < 1e-8


@pytest.mark.numerics
def test_a_step_across_the_end_of_the_ramp_does_not_break_the_balance():
    """The ramp-in r(t) is C1 at t_ramp but its second derivative jumps there, and a step across
    it loses its order: this driven tension-only run (a random design of bench/energy_scan.py,
    t_ramp = 0.959 s, stalls at 1.9 s) lost 2.8e-8 of E(0) in that one step before the end of the
    ramp was a guard (1.3e-10 at 0.9 s, 2.85e-8 from 1.0 s on), and closes to 1e-9 now."""
    traj = sw.simulate(
        alpha=107.07691308599692, kappa=0.20946868636665572, cable="tension_only",
        k=991.1958124979626, c=0.5821054395211855, controller="phase",
        t_ramp=0.9588943683582837, N=14, phi=0.0, A_top=-0.02031612716599297,
        psi_top=1.3399277333594566, A_front=-0.02481655377083192, psi_front=2.9639173544933963,
        A_bottom=0.005546275622470488, psi_bottom=1.9990593226543196,
        A_rear=-0.023481020356059028, psi_rear=5.092804167365414, output_rate=0)
    assert traj.t_final > 1.5  # the run goes well past the ramp's end
    assert abs(traj.energy_balance["residual_rel"]) < 1e-9


@pytest.mark.numerics
def test_energy_balance_of_a_run_that_dissipates_many_times_its_energy():
    """The energy balance (docs/model.md, Energy) closes to 1e-8 of E(0) on a driven run whose
    cables dissipate 145 J, 12 times E(0), over 40 s. A driven run's quadratures restart at
    every event, so the step control holds each stretch's integral to rtol instead of the total
    so far: with the total in the error norm this run closed only to 7.9e-8 (measured before the
    change)."""
    tr = sw.simulate(alpha=158.1662, kappa=0.2031, k=846.3786, c=0.7194, N=15, phi=0.1,
                     controller="phase", t_ramp=0.2678, A_top=-0.0197, psi_top=3.3841,
                     A_front=-0.0094, psi_front=4.1141, A_bottom=0.0019, psi_bottom=4.31,
                     A_rear=-0.0152, psi_rear=4.4404, output_rate=0)
    balance = tr.energy_balance
    assert balance["damping_loss_J"] > 10 * balance["E0_J"]
    assert abs(balance["residual_rel"]) < 1e-8


@pytest.mark.numerics
def test_a_run_that_misses_its_balance_is_integrated_again_tighter():
    """A driven run that pumps 200 E(0) through its dampers (2546 J dissipated, 2607 J of actuator
    work in 40 s, a foot pulling on the ground with -166 N: a random design of
    bench/energy_scan.py) closed its balance to only 1.2e-7 of E(0) at rtol = atol = 1e-10, the
    quadratures' tolerance on those totals. simulate() integrates such a run again with tolerances
    10 and then 100 times tighter: it closes to 1e-9, and its config says so. A run that closes
    at the default keeps it, and a run asked at a looser tolerance is not redone (it asked for
    speed)."""
    design = dict(alpha=122.21331285676361, kappa=0.4738706228865768, k=833.361186344311,
                  c=0.7036041714470853, controller="phase", t_ramp=0.4884617948578516, N=18,
                  phi=0.1, A_top=-0.013798008322758515, psi_top=5.168907259445179,
                  A_front=-0.01532733340695616, psi_front=1.9037879442429178,
                  A_bottom=0.0032290854725575344, psi_bottom=4.106524675682698,
                  A_rear=0.02280419962845944, psi_rear=5.523053199237607, output_rate=0)
    pumped = sw.simulate(**design)
    assert pumped.energy_balance["damping_loss_J"] > 100 * pumped.energy_balance["E0_J"]
    assert abs(pumped.energy_balance["residual_rel"]) < 1e-9
    assert pumped.config.run.rtol == pytest.approx(1e-12)
    assert sw.simulate(output_rate=0).config.run.rtol == 1e-10
    loose = sw.simulate(**design, rtol=1e-8, atol=1e-8)
    assert loose.config.run.rtol == 1e-8 and abs(loose.energy_balance["residual_rel"]) > 1e-8

"""The general spine (docs/model.md, "General spine"): per-cable force laws, per-wheel bodies and
extra cables."""

import math
import re

import numpy as np
import pytest

import spinewalk as sw
from helpers import fd_jacobian_bound
from spinewalk import ParameterError
from spinewalk.analysis import gait
from test_gait_variational import rimless

CABLES = ("top", "front", "bottom", "rear")
SIDES = ("rear", "front")
SHORT = dict(t_end=6.0, output_rate=50.0)


def _explicit(config):
    """Every per-cable and per-wheel value of ``config`` set explicitly, to what it defaults to."""
    out = {}
    for j, cable in enumerate(CABLES):
        law = config.spine.law(j)
        out.update({f"k_{cable}": law.k, f"c_{cable}": law.c, f"cable_{cable}": law.law})
    for h, side in enumerate(SIDES):
        for name, value in zip(("m", "I", "m_l", "l_c", "I_l"), config.walker.body(h)):
            out[f"{name}_{side}"] = value
    return out


def _same_raw(a, b):
    """Two runs' raw kernel output equal to the bit (events, final state and run state, samples)."""
    ra, rb = a.raw, b.raw
    assert ra.outcome == rb.outcome and ra.cause == rb.cause
    for name in ("events", "y_final", "data_final", "out_times", "out_y", "out_feet", "g_min"):
        x, y = getattr(ra, name), getattr(rb, name)
        assert x.shape == y.shape and x.tobytes() == y.tobytes(), name


@pytest.mark.parametrize("params", [{}, {"cable": "tension_only", "alpha": 120, "kappa": 0.5},
                                    {"natural_length": "balance", "prestress": 10}])
def test_overrides_at_the_shared_values_are_the_paper_spine_to_the_bit(params):
    """Every per-cable law and per-wheel body set to the value it defaults to gives the same
    run, bit for bit (the kernel reads the same numbers in the same order of operations)."""
    base = sw.simulate(**params, **SHORT)
    explicit = sw.simulate(**params, **SHORT, **_explicit(base.config))
    _same_raw(base, explicit)
    assert explicit.summary() == base.summary()


def test_per_wheel_defaults():
    """I_l_SIDE defaults to m_l_SIDE L^2 / 12 (the uniform rod of its own mass) unless the shared
    I_l is set; the other bodies to the shared values; the cables' laws to the shared k, c, cable."""
    w = sw.make_config(m_l_front=1.2).walker
    assert w.body(1).I_l == pytest.approx(1.2 * w.L ** 2 / 12, rel=1e-15)
    assert w.body(0).I_l == pytest.approx(0.5 * w.L ** 2 / 12, rel=1e-15)
    assert sw.make_config(m_l_front=1.2, I_l=0.3).walker.body(1).I_l == 0.3
    assert w.total_mass == pytest.approx(0.5 + 0.5 + 0.5 + 1.2, rel=1e-15)
    s = sw.make_config(k=300, k_top=700, cable_bottom="tension_only").spine
    assert s.laws[0] == (700, 5.0, "linear") and s.laws[1] == (300, 5.0, "linear")
    assert s.laws[2].law == "tension_only"


def _period(traj, wheel, n=10):
    """A wheel's mean step period over its last ``n`` forward touchdowns [s]."""
    ev = traj.events
    t = ev["time"].values[(ev["wheel"].values == wheel) & (ev["direction"].values == 1)]
    return (t[-1] - t[-1 - n]) / n


@pytest.mark.numerics
def test_swapped_bodies_swap_the_rimless_wheels():
    """The rimless-wheel limit (l_c = 0, k = c = 0: two uncoupled plain rimless wheels) with a
    heavier, differently inertial front: each wheel's step period is the closed form of its own
    body (to 1e-6, over its touchdowns 30 to 40, where the start has died out as eps^2 ~ 0.58 per
    step), and swapping the front and rear bodies swaps the two periods."""
    # Their hub inertias relative to M R^2 differ (0.175 and 0.25), so do their periods (~3%);
    # the feet drift apart, and a faster front pulls the X apart after ~42 steps: the runs
    # stop at 19 s (~40 steps).
    heavy = {"m": 0.9, "I": 0.07, "m_l": 0.7}
    light = {"m": 0.5, "I": 0.0625, "m_l": 0.5}

    def bodies(front, rear):
        return {**{f"{k}_front": v for k, v in front.items()},
                **{f"{k}_rear": v for k, v in rear.items()}}

    periods = {}
    for name, (front, rear) in {"heavy_front": (heavy, light),
                                "heavy_rear": (light, heavy)}.items():
        traj = sw.simulate(l_c=0, k=0, c=0, output_rate=0, t_end=19, **bodies(front, rear))
        assert traj.summary()["outcome"] == "walking"
        got = {}
        for side, body in (("front", front), ("rear", rear)):
            expected = rimless(sw.make_config(l_c=0, k=0, c=0, **body))[2]
            got[side] = _period(traj, side)
            assert got[side] == pytest.approx(expected, rel=1e-6), (name, side)
        periods[name] = got
    assert periods["heavy_front"]["front"] == pytest.approx(periods["heavy_rear"]["rear"], rel=1e-9)
    assert periods["heavy_front"]["rear"] == pytest.approx(periods["heavy_rear"]["front"], rel=1e-9)
    assert abs(periods["heavy_front"]["front"] / periods["heavy_front"]["rear"] - 1) > 0.01


GENERAL = dict(k_top=900, k_bottom=250, c_front=8, c_rear=2, m_front=0.8, I_front=0.07,
               m_l_rear=0.35, l_c_rear=0.6, I_l_front=0.12)


@pytest.mark.numerics
def test_energy_closes_with_per_cable_laws_and_per_wheel_bodies():
    """E(t) - E(0) + impact and damping losses = 0 with every cable its own and the halves
    different (the same 1e-8 of E(0) as the paper's spine)."""
    traj = sw.simulate(t_end=15.0, output_rate=0, **GENERAL)
    assert traj.summary()["n_steps_front"] > 10
    assert abs(traj.energy_balance["residual_rel"]) < 1e-8
    mixed = sw.simulate(t_end=15.0, output_rate=0, alpha=90, kappa=0.65,
                        cable_top="tension_only", cable_bottom="tension_only")
    assert abs(mixed.energy_balance["residual_rel"]) < 1e-8


@pytest.mark.numerics
def test_cost_of_transport_uses_the_total_mass():
    """M in W+ / (M g Dx) is m + m_l summed over the halves: with one wheel's hub heavier the
    specific resistance of a passive walker stays the work of gravity over M g Dx, i.e. the
    slope's sin(phi) only if M is the walker's real mass (gravity's work counts every body)."""
    traj = sw.simulate(m_front=1.5, t_end=30.0, output_rate=0)
    s = traj.summary()
    assert s["outcome"] == "walking"
    assert s["specific_resistance"] == pytest.approx(math.sin(0.1), rel=1e-6)


@pytest.mark.numerics
def test_exact_jacobian_matches_differences_with_general_bodies_and_cables():
    """The variational Jacobian (complex steps of the dynamics, closed-form impact Jacobian of each
    half's own inertia) against central differences of plain runs, within their own error bound
    (helpers.fd_jacobian_bound) on a limit cycle with per-cable laws and unequal halves."""
    c = gait.limit_cycle(sw.make_config(**GENERAL))
    rmap = gait.ReturnMap(c.config, c.gap_m)
    diff, bound = fd_jacobian_bound(rmap, c.fixed_point, c.jacobian, 1e-4, c.jacobian_error)
    assert diff <= bound, (diff, bound)
    assert bound < 1e-4 * np.max(np.abs(c.jacobian))


@pytest.mark.parametrize("params, field", [
    ({"k_tpo": 3}, "k_top"),
    ({"k_top": -1.0}, "k_top"),
    ({"c_rear": -0.1}, "c_rear"),
    ({"cable_front": "slack"}, "cable_front"),
    ({"m_front": 0.0}, "m_front"),
    ({"l_c_rear": 2.0}, "l_c_rear"),
    ({"I_front": -1.0}, "I_front"),
])
def test_bad_overrides_name_their_field(params, field):
    with pytest.raises(ParameterError, match=f"'{field}'"):
        sw.make_config(**params)


HUB_TO_HUB = {"from": "rear:H", "to": "front:H"}


def test_an_extra_cables_unset_values_are_the_shared_ones():
    """docs/model.md, "General spine": an extra cable's k, c and law default to the shared k, c
    and cable; what it sets is its own. The kernel's record and the gait analysis' choice of
    Jacobian read them through Spine.extra_law."""
    from spinewalk.analysis.return_map import unlocated_switches

    spine = sw.Spine(k=250.0, c=3.0, cable="tension_only",
                     extra_cable=[HUB_TO_HUB, {**HUB_TO_HUB, "k": 40.0, "law": "linear"}])
    assert tuple(spine.extra_law(0)) == (250.0, 3.0, "tension_only")
    assert tuple(spine.extra_law(1)) == (40.0, 3.0, "linear")
    config = sw.make_config(k=250.0, c=3.0, cable="tension_only",
                            extra_cable=[HUB_TO_HUB, {**HUB_TO_HUB, "k": 40.0, "law": "linear"}])
    assert unlocated_switches(config) == ["rear:H-front:H"]


def test_an_extra_cable_without_stiffness_or_damping_changes_nothing():
    """An extra cable with k = c = 0 pulls with exactly 0: the run is the paper's to the bit."""
    base = sw.simulate(**SHORT)
    idle = sw.simulate(**SHORT, extra_cable=[{**HUB_TO_HUB, "k": 0, "c": 0},
                                             {"from": "rear:0.3", "to": "front:T", "k": 0,
                                              "c": 0, "law": "tension_only"}])
    _same_raw(base, idle)
    assert idle.summary()["extra_tension_max_N"] == 0.0


@pytest.mark.numerics
def test_energy_closes_with_extra_cables():
    """The extra cables' elastic energy and damping enter the balance like the four's: with a
    stiff hub-to-hub cable, a tension-only one and unequal halves it closes to 1e-8 of E(0)."""
    traj = sw.simulate(t_end=15.0, output_rate=0, m_front=0.7, extra_cable=[
        {**HUB_TO_HUB, "k": 300, "c": 3},
        {"from": "rear:T", "to": "front:0.6", "k": 150, "law": "tension_only",
         "natural_length": 1.0}])
    s = traj.summary()
    assert s["n_steps_front"] > 10
    assert abs(traj.energy_balance["residual_rel"]) < 1e-8
    assert s["extra_tension_max_N"] > 0


def test_an_extra_cable_starts_at_its_natural_length():
    """By default an extra cable's natural length is its length at the start state (Eq. 22), so
    at the start its tension is its damping force only, 0 with c = 0; the hub-to-hub distance
    there is 2 d sin(alpha / 2) (both hubs at the feet's height above the slope)."""
    config = sw.make_config(extra_cable=[{**HUB_TO_HUB, "c": 0}])
    from spinewalk.model.geometry import extra_cable_lengths

    d, half = config.d, math.radians(config.spine.alpha) / 2
    assert extra_cable_lengths(config)[0] == pytest.approx(2 * d * math.sin(half), rel=1e-12)
    traj = sw.simulate(config, t_end=0.05)
    assert abs(float(traj.timeseries["extra_tension"].values[0, 0])) < 1e-9


@pytest.mark.numerics
def test_exact_jacobian_matches_differences_with_an_extra_cable():
    """The variational Jacobian sees an extra cable's pull (complex steps of the dynamics):
    central differences agree within their own error bound."""
    c = gait.limit_cycle(sw.make_config(extra_cable=[{**HUB_TO_HUB, "k": 200, "c": 2}]))
    rmap = gait.ReturnMap(c.config, c.gap_m)
    diff, bound = fd_jacobian_bound(rmap, c.fixed_point, c.jacobian, 1e-4, c.jacobian_error)
    assert diff <= bound, (diff, bound)


@pytest.mark.parametrize("cable, words", [
    ({"from": "rear:X", "to": "front:H"}, "unknown point name 'X'"),
    ({"from": "middle:H", "to": "front:H"}, "WHEEL rear or front"),
    ({"from": "rear:1.6", "to": "front:H"}, "off the rod"),
    ({"from": "rear:-0.1", "to": "front:H"}, "off the rod"),
    ({"from": "rear:H", "to": "rear:A"}, "from a point to itself"),
    ({"from": "rear:T", "to": "rear:T"}, "from a point to itself"),
    ({"from": "rear:1.2", "to": "front:1.2"}, "zero-length"),
    ({"from": "rear:H", "to": "front:H", "k": -5}, "'k'"),
    ({"from": "rear:H", "to": "front:H", "kk": 5}, "did you mean 'k'"),
    ({"from": "rear:H", "to": "front:H", "A": 0.01}, "a driven extra cable needs a controller"),
])
def test_bad_extra_cables_get_one_clear_error(cable, words):
    with pytest.raises(ParameterError, match=re.escape(words)):
        sw.make_config(extra_cable=[cable])


def test_extra_cables_from_toml(tmp_path):
    """[[spine.extra_cable]] tables next to [spine] cable (the shared law) load as records."""
    path = tmp_path / "spine.toml"
    path.write_text('[spine]\ncable = "tension_only"\nk_top = 800\n\n'
                    '[[spine.extra_cable]]\nfrom = "rear:H"\nto = "front:H"\nk = 120\n\n'
                    '[[spine.extra_cable]]\nfrom = "rear:T"\nto = "front:0.75"\n'
                    'law = "linear"\nnatural_length = 0.9\n')
    config = sw.make_config(**sw.load_toml(path))
    first, second = config.spine.extra_cable
    assert (first.from_, first.to, first.k, first.law) == ("rear:H", "front:H", 120, None)
    assert second.natural_length == 0.9 and second.law == "linear"
    assert config.spine.law(0) == (800, 5.0, "tension_only")


def test_extra_cables_as_one_line_of_text_round_trip():
    """--set extra_cable=... and the explorer's field read records from one line; the explorer's
    TOML and command line write them back to the same configuration."""
    from spinewalk.explore.report import command_line, to_toml
    from spinewalk.model.params import parse_assignment

    name, value = parse_assignment("extra_cable=rear:H front:H k=300; rear:T front:0.75 "
                                   "law=tension_only")
    config = sw.make_config(**{name: value})
    assert [(c.from_, c.to, c.k, c.law) for c in config.spine.extra_cable] == [
        ("rear:H", "front:H", 300, None), ("rear:T", "front:0.75", None, "tension_only")]
    import tomllib

    again = sw.make_config(**sw.model.params.flatten_params(tomllib.loads(to_toml(config)), "x"))
    assert again.spine.extra_cable == config.spine.extra_cable
    assert "extra_cable=rear:H front:H k=300" in command_line(config)


def test_a_rod_whose_inertia_overflows_is_a_parameter_error():
    """L = 1e300 makes m_l L^2 / 12 overflow a float: one ParameterError naming L, not an
    OverflowError (the per-wheel checks compute the same products)."""
    with pytest.raises(ParameterError, match="'L'"):
        sw.make_config(L=1e300)


def test_a_tension_only_extra_cable_gets_central_differences_not_a_wrong_exact_jacobian():
    """A tension-only extra cable's switches are not located (docs/model.md, General spine), so
    the variational Jacobian would miss their jumps: on a hub-to-hub tension-only cable that
    goes slack and taut every step, it gave a largest multiplier of 0.62536 against 0.62993 by
    central differences, with an error estimate of 2e-10. The exact Jacobian is refused with an
    error naming the cable, and a limit cycle asked for "variational" is computed by central
    differences (its method says so), so its multipliers are those of the map."""
    from spinewalk.analysis.cycles import limit_cycle
    from spinewalk.analysis.return_map import ReturnMap

    cfg = sw.make_config(extra_cable=[{"from": "rear:H", "to": "front:H", "k": 300.0,
                                       "law": "tension_only"}])
    cycle = limit_cycle(cfg)  # jacobian="variational" asked, the default
    assert cycle.jacobian_method == "fd" and "finite differences" in cycle.method
    by_fd = limit_cycle(cfg, guess=cycle, jacobian="fd")
    assert np.allclose(cycle.multipliers, by_fd.multipliers, atol=10 * by_fd.multiplier_error)
    with pytest.raises(ParameterError, match="rear:H-front:H"):
        ReturnMap(cfg, cycle.gap_m).linearize(cycle.fixed_point)
    linear = sw.make_config(extra_cable=[{"from": "rear:H", "to": "front:H", "k": 300.0}])
    assert limit_cycle(linear).jacobian_method == "variational"

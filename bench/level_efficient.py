"""The efficient level-ground walker (docs/active.md, "An efficient level walker"): the search
that found the preset ``level-efficient`` and the checks of the design it picks.

    .venv/bin/python bench/level_efficient.py search [--storage sqlite:///out/efficient.db]
    .venv/bin/python bench/level_efficient.py verify [--storage ...] [--preset level-efficient]
    .venv/bin/python bench/level_efficient.py cables [--run] [--storage sqlite:///out/cables.db]

``search`` runs ``spinewalk optimize`` with :data:`SEARCH` (the command docs/active.md prints;
TPE, one worker, seeded: a new study asks the same designs every time), then ``verify``.
``verify`` takes the lowest-cot feasible trial of the study (walks 40 s, no foot lifts off,
>= 0.5 m/s) when the study exists, else the preset, and re-simulates it from scratch: 40 s at the
default tolerances (it must give the stored speed and cot to the bit) and at 100 times tighter
ones (rtol = atol = 1e-12: speed and cot must agree to 1e-3, so that the result is not an
artefact of the integrator), its energy balance, and where the cot's positive work goes over the
evaluation window (braking, impacts, damping, the walker's energy change), with the rimless
wheel's impact yardstick ``COT_impact = (v^2 / (g R)) sin(alpha0) cos^2(alpha0)`` (a point-mass
hub at speed v losing ``1 - cos^2(2 alpha0)`` of its kinetic energy per step of
``2 R sin(alpha0)``) for the design's v, R and alpha0. Exit status 1 when a check fails.

``cables`` is the same search with the four cable strokes in place of the hinge torques
(:data:`CABLE_SEARCH`, 2000 trials; ``--run`` runs it first, about 30 min on one worker): the
lowest-cot feasible design's budget over the window, the damping its strokes alone would cost
(``c int sum_j (du_j/dt)^2 dt``, cable ends held still), and the same design at lower ``c``.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import spinewalk as sw  # noqa: E402
from active_figures import window_budget  # noqa: E402
from spinewalk.model.presets import get_preset  # noqa: E402

STORAGE = "sqlite:///out/efficient.db"
STUDY = "level-efficient-hinge"
BASE = {"phi": 0.0, "controller": "phase", "t_ramp": 0.3}
TRIALS = 1000
#: The search's arguments after ``spinewalk optimize --storage URL`` (docs/active.md prints them).
SEARCH = ["--study", STUDY, "--set", "phi=0", "--set", "controller=phase", "--set", "t_ramp=0.3",
          "--param", "N=8:16:int", "--param", "alpha=90:175", "--param", "kappa=0.1:0.9",
          "--param", "k=20:5000:log", "--param", "c=0:5",
          "--param", "T_rear=-4:4", "--param", "T_front=-4:4",
          "--param", "psi_T_rear=0:6.283", "--param", "psi_T_front=0:6.283",
          "--objective", "cot:min", "--constraint", "walking", "--constraint", "no_lift_off",
          "--constraint", "speed_mps>=0.5", "--sampler", "tpe", "--trials", str(TRIALS),
          "--workers", "1", "--seed", "1"]
CABLE_STORAGE = "sqlite:///out/cables.db"
CABLE_STUDY = "level-efficient-cables"
CABLE_TRIALS = 2000
CABLE_SEARCH = ["--study", CABLE_STUDY, "--set", "phi=0", "--set", "controller=phase",
                "--set", "t_ramp=0.3", "--param", "N=8:16:int", "--param", "alpha=90:175",
                "--param", "kappa=0.1:0.9", "--param", "k=20:5000:log", "--param", "c=0:5",
                "--param", "A_top=-0.08:0.08", "--param", "A_bottom=-0.08:0.08",
                "--param", "A_front=-0.05:0.05", "--param", "A_rear=-0.05:0.05",
                "--param", "psi_top=0:6.283", "--param", "psi_bottom=0:6.283",
                "--param", "psi_front=0:6.283", "--param", "psi_rear=0:6.283",
                "--objective", "cot:min", "--constraint", "walking", "--constraint", "no_lift_off",
                "--constraint", "speed_mps>=0.5", "--sampler", "tpe", "--trials",
                str(CABLE_TRIALS), "--workers", "1", "--seed", "1"]
CABLE_C = (4.0, 3.0, 2.0, 1.5, 1.0, 0.5, 0.0)  # N s/m: the cable design again at these c
TIGHT = 1e-12  # rtol = atol of the tolerance check (the default is 1e-10)
AGREE = 1e-3  # speed [m/s] and cot must agree this well between the two tolerances
BALANCE = 1e-8  # of E(0): the energy balance both runs must close to


def cot_impact(v: float, R: float, N: int, g: float = 9.81) -> float:
    """The impact loss of a point-mass rimless wheel per weight and distance at speed ``v``."""
    a0 = math.pi / N
    return v * v / (g * R) * math.sin(a0) * math.cos(a0) ** 2


def best_trial(storage: str, study_name: str = STUDY, trials: int = TRIALS) -> dict | None:
    """The lowest-cot feasible trial of the study in ``storage`` (None: no such study)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = optuna.load_study(study_name=study_name, storage=storage)
    except KeyError:
        return None
    done = [t for t in study.get_trials(deepcopy=False)  # the first `trials`: what the command asks
            if t.number < trials and t.state.name == "COMPLETE"
            and t.user_attrs.get("spinewalk", {}).get("feasible")]
    if not done:
        return None
    t = min(done, key=lambda t: (t.values[0], t.number))
    m = t.user_attrs["spinewalk"]["measures"]
    return {"number": t.number, "params": {**BASE, **t.params}, "speed": m["speed_mps"],
            "cot": m["cot"], "n_complete": len(done)}


def verify(params: dict, stored: dict | None) -> bool:
    ok = True

    def check(what: str, good: bool) -> None:
        nonlocal ok
        ok &= good
        print(f"  [{'ok' if good else 'FAILED'}] {what}")

    runs = {}
    for label, tol in (("default", None), ("tight", TIGHT)):
        extra = {} if tol is None else {"rtol": tol, "atol": tol}
        traj = sw.simulate(output_rate=2000.0, **params, **extra)
        runs[label] = (traj, traj.summary())
    traj, s = runs["default"]
    _, t = runs["tight"]
    w = traj.config.walker
    print("params:", params)
    for label, (_, x) in runs.items():
        print(f"{label:8s} {x['outcome']} to {x['t_end_s']:.1f} s: v = {x['speed_mps']:.6f} m/s, "
              f"cot = {x['cot']:.6f}, gait period {x['gait_period']}, smallest normal force "
              f"{x['min_normal_force_N']:.3f} N, energy residual {x['energy_residual_rel']:.2e} "
              f"of E(0); W+ {x['actuator_work_J']:.2f} J, W_net {x['actuator_net_work_J']:.2f} J, "
              f"impacts {x['impact_loss_J']:.2f} J, damping {x['damping_loss_J']:.2f} J")
    if stored is not None:
        check(f"re-simulated = stored (trial {stored['number']}): v {stored['speed']}, "
              f"cot {stored['cot']}", (s["speed_mps"], s["cot"]) == (stored["speed"],
                                                                    stored["cot"]))
    check("walks 40 s on level ground", s["outcome"] == "walking" and s["t_end_s"] == 40.0
          and w.phi == 0.0)
    check(f"N = {w.N} <= 16", w.N <= 16)
    check("no stance foot lifts off", s["min_normal_force_N"] > 0)
    check("speed >= 0.5 m/s and cot <= 0.05", s["speed_mps"] >= 0.5 and s["cot"] <= 0.05)
    for label, (_, x) in runs.items():
        check(f"energy balance ({label}) within {BALANCE:g} of E(0)",
              abs(x["energy_residual_rel"]) <= BALANCE)
    dv, dc = abs(t["speed_mps"] - s["speed_mps"]), abs(t["cot"] - s["cot"])
    check(f"rtol = atol = {TIGHT:g}: same outcome, speed and cot within {AGREE:g} "
          f"(|dv| = {dv:.1e} m/s, |dcot| = {dc:.1e})",
          t["outcome"] == s["outcome"] and dv <= AGREE and dc <= AGREE)
    b = window_budget(traj)
    print(f"window (last 10 front steps), per M g Dx: cot {b['cot']:.5f} = braking "
          f"{b['braking']:.5f} + impacts {b['impacts']:.5f} + damping {b['damping']:.5f} + dE "
          f"{b['dE']:+.5f} (closure {b['closure']:.1e})")
    yard = cot_impact(s["speed_mps"], w.R, w.N, w.g)
    print(f"COT_impact = (v^2 / (g R)) sin(alpha0) cos^2(alpha0) at v = {s['speed_mps']:.4f} m/s,"
          f" R = {w.R:g} m, alpha0 = pi/{w.N} = {math.pi / w.N:.4f} rad: {yard:.5f} "
          f"(the walker's impacts: {b['impacts']:.5f})")
    return ok


def run_search(storage: str, args: list[str]) -> None:
    """``spinewalk optimize --storage STORAGE ARGS`` (printed first), from this environment."""
    if storage.startswith("sqlite:///"):
        Path(storage.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
    cmd = ["spinewalk", "optimize", "--storage", storage, *args]
    print(" ".join(cmd), flush=True)
    exe = Path(sys.executable).with_name("spinewalk")
    subprocess.run([str(exe) if exe.exists() else "spinewalk", *cmd[1:]], check=True)


def _budget_line(label: str, traj) -> str:
    s = traj.summary()
    if s["outcome"] != "walking":
        return (f"{label}: {s['outcome']} at {s['t_end_s']:.2f} s (smallest normal force "
                f"{s['min_normal_force_N']:.2f} N)")
    b = window_budget(traj)
    return (f"{label}: v = {s['speed_mps']:.4f} m/s, cot = {b['cot']:.4f} = braking "
            f"{b['braking']:.4f} + impacts {b['impacts']:.4f} + damping {b['damping']:.4f} + dE "
            f"{b['dE']:+.4f}; strokes alone through the dampers {b['stroke_damping']:.4f}; "
            f"smallest normal force {s['min_normal_force_N']:.2f} N")


def cables(storage: str) -> None:
    import optuna

    best = best_trial(storage, CABLE_STUDY, CABLE_TRIALS)
    if best is None:
        raise SystemExit(f"no study {CABLE_STUDY!r} with a feasible trial in {storage}: run "
                         f"with --run first")
    study = optuna.load_study(study_name=CABLE_STUDY, storage=storage)
    trials = [t for t in study.get_trials(deepcopy=False)
              if t.number < CABLE_TRIALS and t.state.name == "COMPLETE"]
    walking = [t for t in trials if t.user_attrs["spinewalk"].get("outcome") == "walking"]
    print(f"study {CABLE_STUDY!r}: {len(trials)} trials, {len(walking)} walk 40 s, "
          f"{best['n_complete']} feasible; smallest c of a walking design "
          f"{min(t.params['c'] for t in walking):.3f} N s/m")
    print(f"lowest cot at >= 0.5 m/s: trial {best['number']}: {best['params']}")
    c0 = best["params"]["c"]
    for c in (c0, *CABLE_C):
        traj = sw.simulate(output_rate=2000.0, **{**best["params"], "c": c})
        print(_budget_line(f"c = {c:.3f}", traj), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("what", choices=("search", "verify", "cables"))
    ap.add_argument("--storage", default=None,
                    help=f"the study's storage (default {STORAGE}; cables: {CABLE_STORAGE})")
    ap.add_argument("--preset", default="level-efficient")
    ap.add_argument("--run", action="store_true", help="cables: run the cable search first")
    a = ap.parse_args()
    if a.what == "cables":
        storage = a.storage or CABLE_STORAGE
        if a.run:
            run_search(storage, CABLE_SEARCH)
        cables(storage)
        return
    a.storage = a.storage or STORAGE
    if a.what == "search":
        run_search(a.storage, SEARCH)
    best = best_trial(a.storage)
    if best is None:
        print(f"no study {STUDY!r} with a feasible trial in {a.storage}: checking the preset "
              f"{a.preset!r}")
        params = dict(get_preset(a.preset).params)
    else:
        print(f"study {STUDY!r}: lowest cot of {best['n_complete']} feasible trials: trial "
              f"{best['number']}")
        params = best["params"]
    sys.exit(0 if verify(params, best) else 1)


if __name__ == "__main__":
    main()

"""A fingerprint of the numbers spinewalk computes: a hash of every array of a set of runs.

A change that claims to leave every number unchanged to the bit (a refactoring of the kernel, a
move of code between modules) prints the same fingerprints before and after::

    .venv/bin/python bench/fingerprint.py --out before.json      # on the old commit
    .venv/bin/python bench/fingerprint.py --compare before.json  # on the new one: exit 1 on a change

Each case hashes (SHA-256) the raw kernel output of one run (outcome, cause, final state and run
state, events, time series, positive work, guard minima, step and evaluation counts), the
observables of its time series and its summary; the gait cases hash one return-map iterate with
its exact Jacobian. The cases cover the passive walker (linear and tension-only cables), each
controller, the hinge torques, each preset, each failure outcome and the border rule.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.analysis import gait

# The run-state slots and guards of the layout the fingerprints were first taken with: later
# layouts append slots and guard groups (stored cause codes are guard indices and never move), and
# a fingerprint compares what both layouts have.
RUN_STATE_SLOTS = 18
GUARDS = 34
NEW_SUMMARY_FIELDS = {"distance_m"}  # summary fields added since (they hash apart)
# Summary fields that no case here defines (None in every one: no extra cables), left out.
UNDEFINED_SUMMARY_FIELDS = {"extra_tension_max_N"}
DRIVEN = {"controller": "phase", "t_ramp": 0.3, "A_bottom": 0.005, "A_top": 0.003,
          "psi_top": 1.0}
SIM_CASES = {
    "default": {},
    "tension_only": {"cable": "tension_only", "alpha": 120, "kappa": 0.5},
    "sine": {"controller": "sine", "f": 1.5, "A_bottom": 0.01, "A_front": 0.004, "t_ramp": 0.5},
    "phase": DRIVEN,
    "phase_tension_only": {**DRIVEN, "cable": "tension_only"},
    "hinge": {"controller": "phase", "T_rear": 0.5, "psi_T_rear": 1.0, "t_ramp": 0.3},
    "fell": {"alpha": 175, "kappa": 0.2, "k": 20, "c": 0.5},
    "stiff": {"k": 2000, "c": 20},
    "no_lift_off": {"k": 50, "c": 0.5, "stop_on_lift_off": True},
    "balance": {"natural_length": "balance", "prestress": 10},
    "level_stall": {"phi": 0.0},
    "slow": {"alpha": 100, "kappa": 0.3, "t_end": 20},
}
PRESETS = ("level-walker", "level-walker-hinge", "paper-fit")
GAIT_CASES = {
    "gait_default": {},
    "gait_tension_only": {"cable": "tension_only", "alpha": 120, "kappa": 0.5},
    "gait_phase": DRIVEN,
    "gait_level_walker": "level-walker",
}


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            a = np.ascontiguousarray(part)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
        else:
            h.update(repr(part).encode())
    return h.hexdigest()[:16]


def _simulate(name: str, params) -> dict:
    config = sw.preset(params) if isinstance(params, str) else sw.make_config(**params)
    traj = sw.simulate(config)
    raw = traj.raw
    ts = traj.timeseries
    observed = [(v, ts[v].values) for v in sorted(ts.data_vars)]
    assert all(traj.summary()[k] is None for k in UNDEFINED_SUMMARY_FIELDS), name
    summary = json.dumps({k: v for k, v in traj.summary().items()
                          if k not in NEW_SUMMARY_FIELDS | UNDEFINED_SUMMARY_FIELDS},
                         sort_keys=True, default=repr)
    return {"kernel": _digest(raw.outcome, raw.cause, raw.t_final, raw.y_final,
                              raw.data_final[:RUN_STATE_SLOTS],
                              raw.events, raw.out_times, raw.out_y, raw.out_feet, raw.out_work,
                              raw.g_min[:GUARDS], raw.lift_off_t, raw.lift_off_wheel, raw.n_steps,
                              raw.n_rhs),
            "timeseries": _digest(*[x for pair in observed for x in pair]),
            "summary": _digest(summary),
            "new_summary_fields": _digest(*[traj.summary().get(k) for k in
                                            sorted(NEW_SUMMARY_FIELDS)]),
            "outcome": traj.outcome.value, "n_rhs": raw.n_rhs}


def _gait(name: str, params) -> dict:
    config = sw.preset(params) if isinstance(params, str) else sw.make_config(**params)
    z, gap = gait.simulated_guess(config)
    rmap = gait.ReturnMap(config, gap)
    step, J = rmap.linearize(z)
    plain = rmap.step(z)
    return {"map": _digest(step.z_next, step.time_s, step.orbit, step.min_normal_force_N,
                           step.border_rule, step.unlocated_switches, J),
            "plain": _digest(plain.z_next, plain.time_s, plain.orbit)}


def _border() -> dict:
    """Map evaluations on both sides of the in-phase gait's corner (l_c = 0: both wheels land at
    one instant), where the border rule applies on one side, with the limit cycle itself."""
    cycle = gait.limit_cycle(sw.make_config(l_c=0.0))
    out = {"cycle": _digest(cycle.fixed_point, cycle.jacobian, cycle.multipliers, cycle.period_s
                            if hasattr(cycle, "period_s") else 0)}
    rmap = gait.ReturnMap(cycle.config, cycle.gap_m)
    for j in range(7):
        for sign in (1.0, -1.0):
            z = cycle.fixed_point.copy()
            z[j] += sign * 1e-4 * max(1.0, abs(z[j]))
            try:
                step, J = rmap.linearize(z)
                out[f"z{j}{sign:+.0f}"] = _digest(step.z_next, step.time_s, step.border_rule, J)
                out[f"z{j}{sign:+.0f}:border"] = step.border_rule
            except gait.GaitError as e:
                out[f"z{j}{sign:+.0f}"] = f"GaitError: {e}"
    return out


def fingerprints() -> dict:
    out = {}
    for name, params in SIM_CASES.items():
        out[name] = _simulate(name, params)
    for name in PRESETS:
        out[f"preset:{name}"] = _simulate(name, name)
    for name, params in GAIT_CASES.items():
        out[name] = _gait(name, params)
    out["border"] = _border()
    out["layout"] = _digest(K.GUARD_DIRECTION[:GUARDS], K.EV_COLS, K.N_OBS)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the fingerprints to this JSON file")
    ap.add_argument("--compare", help="compare with the fingerprints in this JSON file")
    args = ap.parse_args()
    got = fingerprints()
    text = json.dumps(got, indent=1, sort_keys=True)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    if not args.compare:
        print(text)
        return 0
    with open(args.compare) as f:
        want = json.load(f)
    def kept(case):  # fields added since the old fingerprints are not compared
        return {k: v for k, v in case.items() if not k.startswith("new_")} \
            if isinstance(case, dict) else case

    changed = [k for k in sorted(set(want) | set(got)) if kept(want.get(k)) != kept(got.get(k))]
    for k in changed:
        print(f"CHANGED {k}:\n  before {want.get(k)}\n  now    {got.get(k)}")
    print(f"{len(got) - len(changed)} of {len(got)} cases unchanged to the bit"
          + ("" if not changed else f"; {len(changed)} changed"))
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())

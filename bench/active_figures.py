"""Figures of docs/active.md: a driven walker's strokes, actuator powers and work, the
forced-frequency (resonance) scan of the sine controller, and the comparison of the cable drive
with the hinge-torque drive on level ground (from the two level-ground studies).

    .venv/bin/python bench/active_figures.py strokes --preset level-walker \
        --out docs/active/level_walker_strokes.png
    .venv/bin/python bench/active_figures.py resonance --out docs/active/resonance.png
    .venv/bin/python bench/active_figures.py hinge-vs-cables --out docs/active/hinge_vs_cables.png \
        [--cables sqlite:///out/level.db] [--hinges sqlite:///out/hinge.db]

``hinge-vs-cables`` reads the two studies that docs/active.md's ``spinewalk optimize`` commands
write (by default to out/level.db and out/hinge.db; docs/how-to/rebuild-artefacts.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import spinewalk as sw  # noqa: E402
from spinewalk.studies.executors import map_ordered  # noqa: E402


def strokes(preset: str, out: Path, seconds: float = 2.0) -> None:
    traj = sw.simulate(sw.preset(preset))
    ts = traj.timeseries.sel(time=slice(traj.t_final - seconds, None))
    t = ts["time"].values
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for cable in ts["cable"].values:
        axes[0].plot(t, 1e3 * ts["stroke"].sel(cable=cable), label=str(cable))
        axes[1].plot(t, ts["actuator_power"].sel(cable=cable), label=str(cable))
    axes[2].plot(t, ts["actuator_work"], label="positive work $W^+$")
    axes[2].plot(t, ts["actuator_net_work"], label="net work $W_{net}$")
    axes[0].set_ylabel("stroke $u_j$ [mm]")
    axes[1].set_ylabel("power $P_j = -F_j\\,\\dot u_j$ [W]")
    axes[2].set_ylabel("work since t = 0 [J]")
    axes[2].set_xlabel("time [s]")
    axes[0].legend(ncol=4, fontsize=8)
    axes[2].legend(fontsize=8)
    s = traj.summary()
    fig.suptitle(f"preset {preset}: {s['speed_mps']:.3f} m/s, cot {s['cot']:.3f}, last "
                 f"{seconds:g} s of {traj.t_final:g} s", fontsize=10)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


def _run(freq: float, amplitude: float) -> dict:
    s = sw.simulate(controller="sine", f=freq, A_top=amplitude, A_bottom=amplitude,
                    psi_bottom=np.pi, t_ramp=1.0, output_rate=0).summary()
    return {"f": freq, "outcome": s["outcome"], "speed": s["speed_mps"], "cot": s["cot"]}


def resonance(out: Path, amplitude: float = 0.01) -> None:
    from spinewalk.analysis.modes import spine_modes

    freqs = np.round(np.linspace(0.5, 12.0, 47), 4)
    rows = map_ordered(_run, [(float(f), amplitude) for f in freqs])
    passive = sw.simulate(output_rate=0).summary()
    modes = spine_modes(sw.make_config())
    step_f = 1.0 / passive["step_period_s"]
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, constrained_layout=True)
    walk = [r for r in rows if r["outcome"] == "walking" and r["speed"] is not None]
    a.plot([r["f"] for r in walk], [r["speed"] for r in walk], "o-", ms=3, label="driven")
    fails = [r["f"] for r in rows if r not in walk]
    a.plot(fails, [passive["speed_mps"]] * len(fails), "kx", label="does not walk (no speed)")
    a.axhline(passive["speed_mps"], color="0.5", ls=":", label="passive")
    b.plot([r["f"] for r in walk], [r["cot"] for r in walk], "o-", ms=3)
    for ax in (a, b):
        ax.axvline(step_f, color="C3", ls="--", lw=1)
        for fm in [f for f in modes.frequencies_hz if np.isfinite(f) and f > 0]:
            ax.axvline(fm, color="C2", ls=":", lw=1)
    a.set_ylabel("speed [m/s]")
    b.set_ylabel("cost of transport")
    b.set_xlabel("forcing frequency f [Hz] (red: passive step frequency; green: spine modes)")
    a.legend(fontsize=8)
    fig.suptitle(f"sine drive of the top and bottom cables in antiphase, A = {amplitude * 1e3:g} mm, "
                 "paper's slope and spine", fontsize=10)
    fig.savefig(out, dpi=120)
    record = {"rows": rows, "step_frequency_hz": step_f, "passive_speed": passive["speed_mps"],
              "mode_frequencies_hz": [float(f) for f in modes.frequencies_hz if np.isfinite(f)]}
    out.with_suffix(".json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")


# The two level-ground studies of docs/active.md (same space of N and spine shape, same sampler,
# budget, seed, objectives and constraints; the drives differ): default storage, study name.
STUDIES = {
    "cables": ("sqlite:///out/level.db", "level-ground-no-lift-off"),
    "hinges": ("sqlite:///out/hinge.db", "level-ground-hinge-no-lift-off"),
}
LEVEL_BASE = {"phi": 0.0, "controller": "phase", "t_ramp": 0.3}  # the studies' --set values
MATCHED_SPEEDS = (0.3, 0.5, 0.7)  # m/s


def _feasible(storage: str, name: str) -> list[dict]:
    import optuna

    if storage.startswith("sqlite:///") and not Path(storage[len("sqlite:///"):]).is_file():
        raise SystemExit(f"no study database at {storage}: make it with the spinewalk optimize "
                         f"command of study '{name}' in docs/active.md")

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=name, storage=storage)
    out = []
    for t in study.trials:
        rec = t.user_attrs.get("spinewalk", {})
        if t.state.name == "COMPLETE" and rec.get("feasible"):
            out.append({"trial": t.number, "params": t.params, "speed": rec["measures"]["speed_mps"],
                        "cot": rec["measures"]["cot"]})
    return out


def _front(rows: list[dict]) -> list[dict]:
    """The non-dominated designs (speed up, cot down), by speed."""
    front = [r for r in rows if not any(o["speed"] >= r["speed"] and o["cot"] <= r["cot"]
                                        and (o["speed"], o["cot"]) != (r["speed"], r["cot"])
                                        for o in rows)]
    return sorted(front, key=lambda r: r["speed"])


def window_budget(traj) -> dict:
    """Where the positive actuator work of the evaluation window goes (docs/model.md, energy
    balance with actuation): W+ = W- + impact + damping + dE, with W- = W+ - W_net the actuators'
    negative (braking) work, all over the window of the cot (last 10 front steps), in units of
    M g Dx (so that they add up to the cot). ``stroke_damping`` is c int sum_j (du_j/dt)^2 dt over
    the window (trapezoid on the time series), the damping the strokes alone would cost with the
    cable ends held still: the scale of what driving through the dampers costs."""
    from spinewalk import _kernel as K
    from spinewalk.metrics import N_EVAL_STEPS, forward_steps
    from spinewalk.model.packing import pack

    ev = traj.raw.events
    front = forward_steps(ev, 1)
    ends = front[[-(N_EVAL_STEPS + 1), -1]]
    t0, t1 = ends[:, K.EV_T]
    inside = (ev[:, K.EV_T] > t0) & (ev[:, K.EV_T] <= t1)
    w = traj.config.walker
    p = pack(traj.config)
    e, x = [], []
    for row in ends:
        y = row[K.EV_Y_AFTER_COLS]
        feet = row[K.EV_FEET_AFTER_COLS]
        e.append(sum(K.energy(row[K.EV_T], y, K.Packed(p.model, feet.copy()))))
        x.append(0.5 * (feet[0] + w.R * np.sin(y[0]) + feet[2] + w.R * np.sin(y[2])))
    weight_distance = 2 * (w.m + w.m_l) * w.g * (x[1] - x[0])  # level ground: along x
    work_pos = ends[1, K.EV_WORK_POS] - ends[0, K.EV_WORK_POS]
    work_net = ends[1, K.EV_WORK_NET] - ends[0, K.EV_WORK_NET]
    impact = ev[inside, K.EV_KE_LOSS].sum()
    damping = ends[1, K.EV_Y_AFTER + K.Y_DAMP] - ends[0, K.EV_Y_AFTER + K.Y_DAMP]
    parts = {"cot": work_pos, "braking": work_pos - work_net, "impacts": impact,
             "damping": damping, "dE": e[1] - e[0]}
    out = {k: float(v / weight_distance) for k, v in parts.items()}
    out["closure"] = out["cot"] - sum(out[k] for k in ("braking", "impacts", "damping", "dE"))
    out["impact_per_step_J"] = float(impact / (2 * N_EVAL_STEPS))
    ts = traj.timeseries.sel(time=slice(t0, t1))
    rate2 = (ts["stroke_rate"].values ** 2).sum(axis=1)
    t = ts["time"].values
    stroke_damping = traj.config.spine.c * float(np.sum(0.5 * (rate2[1:] + rate2[:-1]) * np.diff(t)))
    out["stroke_damping"] = stroke_damping / weight_distance
    return out


def _design(drive: str, row: dict) -> dict:
    """Re-simulate one study design from scratch: its summary, gait and the window's budget."""
    traj = sw.simulate(output_rate=2000.0, **LEVEL_BASE, **row["params"])
    s = traj.summary()
    if (s["speed_mps"], s["cot"]) != (row["speed"], row["cot"]):
        raise SystemExit(f"{drive} trial {row['trial']}: re-simulated {s['speed_mps']}, {s['cot']} "
                         f"!= stored {row['speed']}, {row['cot']}")
    return {"drive": drive, "trial": row["trial"], "params": row["params"],
            "stored": {"speed": row["speed"], "cot": row["cot"]},
            "summary": {k: s[k] for k in ("speed_mps", "cot", "step_period_s", "gait_period",
                                          "min_normal_force_N", "actuator_work_J",
                                          "actuator_net_work_J", "impact_loss_J",
                                          "damping_loss_J", "energy_residual_rel")},
            "window": window_budget(traj)}


def hinge_vs_cables(out: Path, storages: dict[str, str]) -> None:
    """``storages``: the storage URL of each drive's study (``STUDIES``' names)."""
    studies = {d: (storages[d], STUDIES[d][1]) for d in STUDIES}
    feasible = {d: _feasible(*studies[d]) for d in STUDIES}
    fronts = {d: _front(rows) for d, rows in feasible.items()}
    picks = []
    for v in MATCHED_SPEEDS:
        for d in STUDIES:
            fast = [r for r in feasible[d] if r["speed"] >= v]
            if fast:
                picks.append((v, d, min(fast, key=lambda r: r["cot"])))
    designs = [dict(_design(d, r), matched_speed=v) for v, d, r in picks]
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    for i, d in enumerate(STUDIES):
        rows, front = feasible[d], fronts[d]
        ax.plot([r["speed"] for r in rows], [r["cot"] for r in rows], ".", color=f"C{i}",
                alpha=0.25, ms=4)
        ax.step([r["speed"] for r in front], [r["cot"] for r in front], "o-", where="pre",
                color=f"C{i}", ms=4, label=f"{d}: front of {len(rows)} walking designs")
    for x in designs:
        i = list(STUDIES).index(x["drive"])
        ax.plot(x["summary"]["speed_mps"], x["summary"]["cot"], "s", mfc="none", color=f"C{i}",
                ms=10)
    for v in MATCHED_SPEEDS:
        ax.axvline(v, color="0.7", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("cost of transport (positive actuator work / M g Dx)")
    ax.set_title("level ground, 40 s from Eq. 22, no lift-off: phase-clocked cable strokes vs "
                 "hinge torques\n(800 NSGA-II trials each; squares: lowest cot at >= 0.3, 0.5, "
                 "0.7 m/s)", fontsize=9)
    ax.legend(fontsize=8)
    fig.savefig(out, dpi=120)
    record = {"studies": studies, "base": LEVEL_BASE,
              "feasible": {d: len(r) for d, r in feasible.items()},
              "fronts": {d: [{k: r[k] for k in ("trial", "speed", "cot")} for r in f]
                         for d, f in fronts.items()},
              "matched": designs}
    out.with_suffix(".json").write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")
    for x in designs:
        s, b = x["summary"], x["window"]
        print(f"{x['matched_speed']:.1f} {x['drive']:6s} trial {x['trial']:3d} N={x['params']['N']:2d}"
              f" v={s['speed_mps']:.3f} cot={s['cot']:.4f} | braking {b['braking']:.4f} impacts "
              f"{b['impacts']:.4f} damping {b['damping']:.4f} dE {b['dE']:+.4f} "
              f"(closure {b['closure']:.1e}) c int du^2 {b['stroke_damping']:.4f} | "
              f"W+ {s['actuator_work_J']:.1f} J, Wnet "
              f"{s['actuator_net_work_J']:.1f} J, impacts {s['impact_loss_J']:.1f} J, damping "
              f"{s['damping_loss_J']:.1f} J")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("strokes", "resonance", "hinge-vs-cables"))
    ap.add_argument("--preset", default="level-walker")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cables", default=STUDIES["cables"][0],
                    help="storage of the cable-stroke study (hinge-vs-cables)")
    ap.add_argument("--hinges", default=STUDIES["hinges"][0],
                    help="storage of the hinge-torque study (hinge-vs-cables)")
    a = ap.parse_args()
    if a.what == "strokes":
        strokes(a.preset, a.out)
    elif a.what == "resonance":
        resonance(a.out)
    else:
        hinge_vs_cables(a.out, {"cables": a.cables, "hinges": a.hinges})

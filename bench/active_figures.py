"""Figures of docs/active.md: a driven walker's strokes, actuator powers and work, and the
forced-frequency (resonance) scan of the sine controller.

    .venv/bin/python bench/active_figures.py strokes --preset level-walker \
        --out docs/active/level_walker_strokes.png
    .venv/bin/python bench/active_figures.py resonance --out docs/active/resonance.png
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


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("strokes", "resonance"))
    ap.add_argument("--preset", default="level-walker")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    strokes(a.preset, a.out) if a.what == "strokes" else resonance(a.out)

"""The phase between the two wheels' legs on the step terrain: how it wanders, and how the chance
of failing depends on it (docs/mesh.md, "The walker's leg phase wanders").

    .venv/bin/python bench/leg_phase.py [--sigmas 0.03,0.02,0.012] [--walkers 200] [--steps 1000]
        [--seed 1] [--set NAME=VALUE ...]

Walkers of the default walker (with the --set values on top) step from the start on the step
terrain (``terrain = steps``), front touchdown to front touchdown, with
:func:`spinewalk.analysis.mesh.front_steps` (fresh draws each step, from ``default_rng(seed)``);
a walker that fails starts again. At each front touchdown the leg phase is the feet's gap along
the slope, less the start's, modulo the leg spacing 2 R sin(pi / N), wrapped to half a spacing
either side: the rear foot's place within its legs' cycle, seen from the front foot. The gait
has no force that restores it (the return map's multiplier 1).

For each sigma it prints, as JSON lines: the root-mean-square change of the phase over 10, 50
and 200 steps of the walkers that did not fail in between, over the square root of the steps
(constant for a random walk, growing for a drift); the failures per step in bins of the phase
(touchdowns 5 and more steps after a start); the walkers' own MFPT from the start (their steps
over their failures, S / F); and the MFPT of a chain on the phase alone, fitted to the same
walks: the phase in CHAIN_BINS bins, a transition every CHAIN_LAG steps, to failure where the
walker failed within them. If the phase and its chance of failing are the whole story (the other
coordinates forget in a few steps, the return map's next multipliers being 0.62 and less), the
chain's MFPT from the start agrees with the walkers'.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from spinewalk import _kernel as K
from spinewalk.analysis.mesh import (
    GAP,
    front_steps,
    leg_phase,
    leg_spacing,
    markov_coordinates,
    start_state,
)
from spinewalk.model.params import Config

BINS = 8
SETTLE = 5  # touchdowns after a start before its failures are counted in the phase bins
CHAIN_BINS = 40
CHAIN_LAG = 20


def starts(config: Config, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """``n`` copies of the start, each with its own draw of the rear's first offset."""
    y0, d0 = start_state(config)
    ys = np.repeat(y0[None, :], n, axis=0)
    datas = np.repeat(d0[None, :], n, axis=0)
    datas[:, K.D_NEXT[K.REAR]] = config.terrain.terrain_sigma * rng.standard_normal(n)
    return ys, datas


def walk(config: Config, walkers: int, steps: int, seed: int):
    """Each touchdown's gap (steps x walkers), whether the step from it failed, and its age."""
    rng = np.random.default_rng(seed)
    sigma = config.terrain.terrain_sigma
    phi = config.walker.phi
    ys, datas = starts(config, walkers, rng)
    gap0 = markov_coordinates(ys[:1], datas[:1], phi)[0, GAP]
    gaps = np.empty((steps, walkers))
    failed = np.empty((steps, walkers), dtype=bool)
    age = np.zeros((steps, walkers), dtype=np.int64)
    for t in range(steps):
        gaps[t] = markov_coordinates(ys, datas, phi)[:, GAP]
        if t:
            age[t] = np.where(failed[t - 1], 0, age[t - 1] + 1)
        outcome, cause, _, y1, d1, _ = front_steps(config, ys, datas,
                                                   sigma * rng.standard_normal(walkers),
                                                   sigma * rng.standard_normal((walkers, 2)))
        ok = (outcome == K.WALKING) & (cause == K.EndCause.FRONT_STEPS.value)
        failed[t] = ~ok
        y_new, d_new = starts(config, walkers, rng)
        ys = np.where(ok[:, None], y1, y_new)
        datas = np.where(ok[:, None], d1, d_new)
    return gaps - gap0, failed, age


def phase_chain(phase: np.ndarray, failed: np.ndarray, age: np.ndarray, spacing: float):
    """The MFPT from the start and the stationary one (steps) of the chain on the phase alone
    (module docstring); None where the walks are too short for it (no transition from the
    start's bin, or bins whose walkers never failed: the chain's MFPT would be infinite)."""
    steps, _ = phase.shape
    bins = np.clip(((phase + spacing / 2) / spacing * CHAIN_BINS).astype(int), 0, CHAIN_BINS - 1)
    counts = np.zeros((CHAIN_BINS, CHAIN_BINS + 1))
    for t in range(SETTLE, steps - CHAIN_LAG):
        settled = age[t] >= SETTLE
        to = np.where(failed[t:t + CHAIN_LAG].any(axis=0), CHAIN_BINS, bins[t + CHAIN_LAG])
        np.add.at(counts, (bins[t][settled], to[settled]), 1)
    rows = counts.sum(axis=1)
    seen = rows > 0
    Q = (counts[:, :CHAIN_BINS] / np.maximum(rows, 1)[:, None])[np.ix_(seen, seen)]
    first = bins[SETTLE][age[SETTLE] == SETTLE] if steps > SETTLE else []  # the first starts
    if len(Q) == 0 or len(first) == 0 or not np.all(seen[first]):
        return None
    try:
        visits = np.linalg.solve(np.eye(len(Q)) - Q, np.ones(len(Q)))
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(visits)) or np.any(visits < 0):
        return None
    index = np.cumsum(seen) - 1
    from_start = SETTLE + CHAIN_LAG * float(np.mean(visits[index[first]]))
    lam = float(np.max(np.abs(np.linalg.eigvals(Q))))
    return {"mfpt_from_start": from_start, "mfpt_stationary": CHAIN_LAG / (1 - lam),
            "bins_seen": int(seen.sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sigmas", default="0.03,0.02,0.012")
    ap.add_argument("--walkers", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", dest="set_", action="append", default=[])
    args = ap.parse_args()
    params = dict(item.split("=", 1) for item in args.set_)
    for sigma in (float(s) for s in args.sigmas.split(",")):
        config = Config().replace(**{**params, "terrain": "steps", "terrain_sigma": sigma})
        spacing = leg_spacing(config)
        t0 = time.perf_counter()
        gaps, failed, age = walk(config, args.walkers, args.steps, args.seed)
        phase = leg_phase(gaps, 0.0, spacing)
        rms = {}
        for lag in (10, 50, 200):
            if lag >= args.steps:
                continue
            alive = age[lag:] == age[:-lag] + lag
            moved = leg_phase(phase[lag:] - phase[:-lag], 0.0, spacing)[alive]
            rms[lag] = float(np.sqrt(np.mean(moved ** 2) / lag))
        counted = age >= SETTLE
        edges = np.linspace(-spacing / 2, spacing / 2, BINS + 1)
        which = np.clip(np.digitize(phase[counted], edges) - 1, 0, BINS - 1)
        bins = [{"phase_m": [round(float(edges[b]), 4), round(float(edges[b + 1]), 4)],
                 "touchdowns": int(np.sum(which == b)),
                 "failures": int(np.sum(failed[counted][which == b]))} for b in range(BINS)]
        walked = int(failed.size)  # every touchdown's step, failed or not
        chain = phase_chain(phase, failed, age, spacing) if failed.any() else None
        print(json.dumps({"sigma": sigma, "walkers": args.walkers, "steps": args.steps,
                          "leg_spacing_m": spacing, "rms_per_sqrt_step_m": rms,
                          "failures": int(failed.sum()),
                          "walkers_mfpt": walked / failed.sum() if failed.any() else None,
                          "phase_chain": chain, "phase_bins": bins,
                          "seconds": round(time.perf_counter() - t0, 1)}), flush=True)


if __name__ == "__main__":
    main()

"""Benchmark of the Gymnasium environment: its steps per second (event mode) against a plain
``simulate`` of the same length.

    .venv/bin/python bench/bench_env.py [--what both|env|simulate] [--episodes 20] [--action 0]
                                        [--json FILE]

One episode is the ``level-walker`` preset's 40 s run: in the environment, ``reset`` and one
``step`` per front touchdown (about 210 steps) to the run's ``t_end``, with zero actions (the
preset's strokes) and with the action 0.2 at every step (every amplitude corrected by 0.2 of its
bound: the strokes' feedback path, with the blend); as a plain run, ``spinewalk.simulate`` of
the same walker with ``output_rate = 0`` (events only, as the environment keeps) and with the
default 200 Hz time series, each with its ``summary()``. Measured in this process after a
warm-up episode (the numba cache loaded), CPU and wall seconds of ``--episodes`` episodes,
interleaved so that a drifting machine loads all alike. Goal: environment / simulate <= 1.5.

``--what env`` or ``--what simulate`` runs only one side (for a whole-process comparison with
an external timer: the same number of episodes, start-up included); ``--action A`` gives the
``--what env`` side's action at every step (default 0: the preset's strokes).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import spinewalk as sw
from spinewalk.control.env import WalkerEnv

GOAL = 1.5


def env_episode(env: WalkerEnv, action: float = 0.0) -> int:
    env.reset(seed=0)
    a = np.full(env.action_space.shape, action, dtype=np.float32)
    n = 0
    while True:
        _, _, term, trunc, _ = env.step(a)
        n += 1
        if term or trunc:
            return n


def simulate_episode(config, output_rate: float) -> int:
    traj = sw.simulate(config, output_rate=output_rate)
    traj.summary()
    return traj.n_steps(1)


def timed(fn) -> tuple[float, float, int]:
    c0, t0 = time.process_time(), time.perf_counter()
    n = fn()
    return time.process_time() - c0, time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--what", choices=("both", "env", "simulate"), default="both")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--action", type=float, default=0.0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    config = sw.preset("level-walker")
    env = WalkerEnv(config)
    sides = {"env": lambda: env_episode(env),
             "env_action_0.2": lambda: env_episode(env, 0.2),
             "simulate_events": lambda: simulate_episode(config, 0.0),
             "simulate_200Hz": lambda: simulate_episode(config, 200.0)}
    if args.what == "env":
        sides = {"env": lambda: env_episode(env, args.action)}
    elif args.what == "simulate":
        sides = {"simulate_events": sides["simulate_events"]}
    for fn in sides.values():  # warm-up: the kernels from numba's cache
        fn()
    cpu = {k: 0.0 for k in sides}
    wall = {k: 0.0 for k in sides}
    steps = {k: 0 for k in sides}
    for _ in range(args.episodes):
        for k, fn in sides.items():
            c, w, n = timed(fn)
            cpu[k] += c
            wall[k] += w
            steps[k] += n
    out = {k: {"cpu_s": cpu[k], "wall_s": wall[k], "front_steps": steps[k],
               "steps_per_cpu_s": steps[k] / cpu[k]} for k in sides}
    print(f"{'':18s} {'front steps':>12s} {'CPU s':>8s} {'wall s':>8s} {'steps/CPU s':>12s}")
    for k, v in out.items():
        print(f"{k:18s} {v['front_steps']:12d} {v['cpu_s']:8.3f} {v['wall_s']:8.3f} "
              f"{v['steps_per_cpu_s']:12.0f}")
    if "env" in out and "simulate_events" in out:
        for mine in ("env", "env_action_0.2"):
            for ref in ("simulate_events", "simulate_200Hz"):
                ratio = out[mine]["cpu_s"] / out[ref]["cpu_s"]
                out[f"{mine}_over_{ref}"] = ratio
                print(f"{mine} / {ref}: {ratio:.3f} of the CPU time "
                      f"(goal <= {GOAL}: {'met' if ratio <= GOAL else 'missed'})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()

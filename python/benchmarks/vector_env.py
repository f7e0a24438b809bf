"""Steps per second of VectorTrackingEnv (every env stepped in Rust in one call) against
gymnasium's SyncVectorEnv of the scalar TrackingEnv, for 1 and 64 environments.

    .venv/bin/python python/benchmarks/vector_env.py [--steps 20000] [--reps 5]

Reports the median over repetitions of environment steps per second (num_envs x calls / s).
"""
import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import auvtrack

parser = argparse.ArgumentParser()
parser.add_argument("--steps", type=int, default=20000, help="environment steps per measurement")
parser.add_argument("--reps", type=int, default=5)
args = parser.parse_args()


def rate(env, n):
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(64, n, 2))
    calls = max(1, args.steps // n)
    t = time.perf_counter()
    for i in range(calls):
        env.step(actions[i % 64])
    return calls * n / (time.perf_counter() - t)


for n in (1, 64):
    make = {
        "VectorTrackingEnv": lambda: auvtrack.VectorTrackingEnv(n),
        "SyncVectorEnv(TrackingEnv)": lambda: gym.vector.SyncVectorEnv([auvtrack.TrackingEnv for _ in range(n)]),
    }
    # Interleaved repetitions, so that both see the same machine.
    rates = {k: [] for k in make}
    for _ in range(args.reps):
        for k, f in make.items():
            rates[k].append(rate(f(), n))
    for k, r in rates.items():
        print(f"{n:>3} envs  {k:<28} {statistics.median(r):>12,.0f} steps/s (median of {len(r)})")

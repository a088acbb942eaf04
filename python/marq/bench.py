"""Env steps per second through Python: one `MarqEnv` stepped from a Python loop (Gymnasium's
wrappers off), and `MarqVectorEnv` stepping N envs per call in Rust on every core, for the paper's
env (dist-err, 2 s actions, training wind) and the flight profile's (0.2 s actions). Random actions
in [-1, 1], episodes reset as they end; the action sampling is outside the timed loop.

    python -m marq.bench [--json] [--seconds S] [--num-envs N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from .env import MarqEnv, MarqVectorEnv


def _single(agent: str, profile: str, seconds: float) -> float:
    env = MarqEnv(agent, profile)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 4)).astype(np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in acts[:256]:
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset()
        n += 256
    return n / (time.perf_counter() - t0)


def _vector(agent: str, profile: str, num_envs: int, seconds: float) -> float:
    env = MarqVectorEnv(num_envs, agent, profile)
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (64, num_envs, 4)).astype(np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in acts:
            env.step(a)
        n += num_envs * len(acts)
    return n / (time.perf_counter() - t0)


def measure(seconds: float = 3.0, num_envs: int = 64) -> dict:
    out = {
        "threads": int(os.environ.get("RAYON_NUM_THREADS", os.cpu_count() or 1)),
        "num_envs": num_envs,
        "python": platform.python_version(),
    }
    for name, (agent, profile) in {"paper": ("dist-err", "physical"), "flight": ("ser", "flight")}.items():
        out[f"{name}_single_steps_per_s"] = _single(agent, profile, seconds)
        out[f"{name}_vector_steps_per_s"] = _vector(agent, profile, num_envs, seconds)
    return out


def main() -> None:
    p = argparse.ArgumentParser(prog="python -m marq.bench", description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--seconds", type=float, default=3.0, help="per measurement")
    p.add_argument("--num-envs", type=int, default=64)
    a = p.parse_args()
    m = measure(a.seconds, a.num_envs)
    if a.json:
        print(json.dumps(m))
        return
    for name, what in [("paper", "paper env (dist-err, 2 s actions)"), ("flight", "flight env (0.2 s actions)")]:
        print(f"{what:<36} one env {m[name + '_single_steps_per_s']:>9.0f} steps/s   "
              f"{m['num_envs']} envs {m[name + '_vector_steps_per_s']:>9.0f} steps/s ({m['threads']} threads)")


if __name__ == "__main__":
    main()

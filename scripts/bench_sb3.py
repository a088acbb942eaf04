"""SB3 PPO vs marq's PPO on one marq env (see bench-sb3.sh). Both train the same agent's env with
8 envs x 256 steps, batch 64, 10 epochs, lr 3e-4, gamma 0.99, GAE 0.95, clip 0.2, separate tanh
64-64 actor and critic, log-std 0: marq's defaults are SB3's. Returns are the mean of the last 100
finished training episodes (both report it the same way: SB3's ep_info_buffer, marq's curve)."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env

import marq
from marq.sb3 import make_vec_env


def sb3(agent: str, steps: int, seed: int) -> dict:
    venv = make_vec_env(agent, n_envs=8, seed=seed)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=64, n_epochs=10, learning_rate=3e-4,
                gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
                max_grad_norm=0.5, seed=seed, device="cpu", verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh,
                                   log_std_init=0.0))
    t0 = time.perf_counter()
    model.learn(steps)
    wall = time.perf_counter() - t0
    rets = [e["r"] for e in model.ep_info_buffer]
    return {"steps": int(model.num_timesteps), "wall_s": wall, "steps_per_s": model.num_timesteps / wall,
            "mean_return_last_100": float(np.mean(rets)) if rets else None}


def rollout_rate(agent: str, seconds: float = 3.0) -> float:
    """SB3's VecEnv interface alone (no learner): env steps/s of 8 envs."""
    venv = make_vec_env(agent, n_envs=8, seed=0)
    venv.reset()
    a = np.zeros((8, 4), np.float32)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        venv.step(a)
        n += 8
    return n / (time.perf_counter() - t0)


def untrained(agent: str, seed: int) -> float:
    """Mean return of 8 episodes of an untrained policy: actions ~ N(0, 1) (both trainers start at
    log-std 0 with means near 0), clipped to [-1, 1]."""
    env = marq.make_vec(agent, num_envs=8)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    total, done = np.zeros(8), np.zeros(8, bool)
    while not done.all():
        _, r, te, tr, _ = env.step(np.clip(rng.normal(size=(8, 4)), -1, 1).astype(np.float32))
        total += np.where(done, 0.0, r)
        done |= te | tr
    return float(total.mean())


def ours(agent: str, steps: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        r = marq.train(os.path.join(d, agent), agent, steps=steps, seed=seed)
    return {"steps": r["steps"], "wall_s": r["wall_s"], "steps_per_s": r["steps"] / r["wall_s"],
            "mean_return_last_100": r["final_mean_return"]}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--agent", default="dist-err")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--torch-threads", type=int, default=1,
                   help="torch's intra-op threads (1: a 64-64 MLP gains nothing from more on a shared 2-core machine)")
    a = p.parse_args()
    torch.set_num_threads(a.torch_threads)
    check_env(marq.make(a.agent), warn=True)
    out = {
        "agent": a.agent,
        "steps": a.steps,
        "seed": a.seed,
        "torch_threads": torch.get_num_threads(),
        "load_before": os.getloadavg()[0],
        "sb3_vecenv_steps_per_s": rollout_rate(a.agent),
        "untrained_mean_return": untrained(a.agent, a.seed),
        "marq": ours(a.agent, a.steps, a.seed),
        "sb3": sb3(a.agent, a.steps, a.seed),
        "load_after": os.getloadavg()[0],
    }
    if a.json:
        print(json.dumps(out))
        return
    print(f"{a.agent}, {a.steps} steps, seed {a.seed} (load {out['load_before']:.1f} before, {out['load_after']:.1f} after)")
    print(f"SB3 VecEnv interface alone: {out['sb3_vecenv_steps_per_s']:.0f} env steps/s (8 envs)")
    print(f"untrained policy (actions ~ N(0, 1), clipped): mean return {out['untrained_mean_return']:.3f}")
    for k in ("marq", "sb3"):
        r = out[k]
        print(f"{k:>5} PPO: {r['steps']} steps in {r['wall_s']:.1f} s = {r['steps_per_s']:.0f} steps/s; "
              f"mean return of the last 100 episodes {r['mean_return_last_100']:.3f}")


if __name__ == "__main__":
    main()
